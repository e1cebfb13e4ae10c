#pragma once
// The actor encoders behind the paper's ablations (spec §6.7, decision D10), each an ActorNet with a hand-written
// backward, float and double:
//   "spikegtr_mean"  SpikGTrMeanActor  §6.7.2  SpikeGTr trunk, mean over the n valid rows, fc1 bias once, head H
//   "atf_only"       SpikGMFActor      §6.7.3  LIF embedding (leak 0.5), ATF sum with the bias n times, head H
//   "spike_lstm"     SpikLSTMActor     §6.7.1  stateless spiking LSTM (erf surrogate, no tanh), readout at n'-1, head H
//   "gtr_dnn"        GTrMeanActor      §6.7.4  GTr DNN trunk, mean over n, ReLU head [h ; fc1] -> fc2 -> out
//   "gtr_dnn_wide"   the same DNN at the SNN's widths (spec 6.8 item 11: the SNN-vs-DNN energy comparison, D11)
// Head H (spiking variants): fc1 LIF on the pooled current, host LIF, fc2 LIF on [host spikes ; fc1 spikes], leaky
// output, T steps, differentiated reset. Only valid rows are computed; outputs never depend on padding.
// Parameter names: actor.enc.*, actor.fc1.*, actor.host.* (spiking only), actor.fc2.*, actor.out.*.
#include <memory>
#include <string>
#include <vector>

#include "snn/config.h"
#include "snn/net.h"

namespace casrl::snn {

// Widths of the GTr DNN actor; the defaults are the reference's GTrMeanActor (spec §6.7.4, 2,074,123 parameters).
struct GtrDnnConfig {
  int emb = 256;
  int heads = 8;
  int head_dim = 128;
  int mlp_hidden = 256;
  int fc1 = 256;
  int fc2 = 128;
  int n_actions = 11;
  double gate_bias = 2.0;
  double ln_eps = 1e-5;
};

// "gtr_dnn": the reference's ratio to the SNN — half of E, M, A, F (at least 1), the same heads and head width.
// The paper SNN widths (512/512/512/256, 8 x 128) give exactly the §6.7.4 sizes (256/256/256/128, 8 x 128).
GtrDnnConfig gtr_dnn_config(const ActorConfig& a);
// "gtr_dnn_wide": E, M, A, F of the SNN itself.
GtrDnnConfig gtr_dnn_wide_config(const ActorConfig& a);

// Common part of the ablation actors: the parameter set and a backward that can also return input gradients.
template <class S>
class AblationActor : public ActorNet<S> {
 public:
  ParamSet<S>& params() override { return ps_; }
  const ParamSet<S>& params() const override { return ps_; }
  void backward(const std::vector<S>& dlogits) override { backward_inputs(dlogits, nullptr, nullptr); }
  // Backward of the last forward given dL/dlogits [B, K]; accumulates into params().grad (call zero_grad first).
  // dhost [B, 4] / dother [P, 7] in the batch's row order (optional) receive the input gradients (overwritten).
  virtual void backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) = 0;

 protected:
  ParamSet<S> ps_;
};

// n = 0 pools to 0, so fc1 gets its bias only (the reference divides by 0: NaN that never fires, NaN fc1 gradients,
// defect 6.8 item 5; it never feeds n = 0).
template <class S>
class SpikeGtrMeanActor final : public AblationActor<S> {
 public:
  explicit SpikeGtrMeanActor(const ActorConfig& cfg);
  ~SpikeGtrMeanActor() override;
  std::string encoder() const override { return "spikegtr_mean"; }
  int n_actions() const override;
  void forward(const Batch<S>& batch, std::vector<S>& logits) override;
  void backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) override;
  std::vector<LayerSpikes> spike_counts() const override;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// n = 0 gives a zero fc1 current, as in the reference.
template <class S>
class AtfOnlyActor final : public AblationActor<S> {
 public:
  explicit AtfOnlyActor(const ActorConfig& cfg);
  ~AtfOnlyActor() override;
  std::string encoder() const override { return "atf_only"; }
  int n_actions() const override;
  void forward(const Batch<S>& batch, std::vector<S>& logits) override;
  void backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) override;
  std::vector<LayerSpikes> spike_counts() const override;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// Hidden width = cfg.emb (512 in the paper), fc1 = cfg.atf. The LSTM runs once per forward; its output feeds the
// head at all T steps (spec §6.7.1, defect 6.8 item 9), so its backward receives the summed gradient.
// n = 0: the readout index is clipped to 1 as in the reference, which then reads one padding row; here that row is
// the reference's normalised padding row (never the batch's padding values).
template <class S>
class SpikeLstmActor final : public AblationActor<S> {
 public:
  explicit SpikeLstmActor(const ActorConfig& cfg);
  ~SpikeLstmActor() override;
  std::string encoder() const override { return "spike_lstm"; }
  int n_actions() const override;
  void forward(const Batch<S>& batch, std::vector<S>& logits) override;
  void backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) override;
  std::vector<LayerSpikes> spike_counts() const override;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// n = 0 pools to 0 (the reference divides by 0 and outputs NaN, defect 6.8 item 5; it never feeds n = 0).
template <class S>
class GtrDnnActor final : public AblationActor<S> {
 public:
  GtrDnnActor(const GtrDnnConfig& cfg, std::string encoder_name = "gtr_dnn");
  ~GtrDnnActor() override;
  std::string encoder() const override { return name_; }
  int n_actions() const override;
  void forward(const Batch<S>& batch, std::vector<S>& logits) override;
  void backward_inputs(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) override;
  struct Impl;

 private:
  std::string name_;
  std::unique_ptr<Impl> impl_;
};

extern template class SpikeGtrMeanActor<float>;
extern template class SpikeGtrMeanActor<double>;
extern template class AtfOnlyActor<float>;
extern template class AtfOnlyActor<double>;
extern template class SpikeLstmActor<float>;
extern template class SpikeLstmActor<double>;
extern template class GtrDnnActor<float>;
extern template class GtrDnnActor<double>;

}  // namespace casrl::snn
