#pragma once
// The GTrMean DNN critic (README §5, spec §6.6): ReLU embedding, one pre-LayerNorm gated transformer layer with
// causal softmax attention, mean over the valid agents, ReLU head on [host ; fc1]. Forward caches for backward.
#include <memory>
#include <string>
#include <vector>

#include "core/rng.h"
#include "snn/batch.h"
#include "snn/config.h"
#include "snn/params.h"

namespace casrl::snn {

template <class S>
class Critic {
 public:
  explicit Critic(const CriticConfig& cfg);
  ~Critic();
  Critic(Critic&&) noexcept;
  Critic& operator=(Critic&&) noexcept;

  const CriticConfig& config() const { return cfg_; }
  ParamSet<S>& params() { return ps_; }
  const ParamSet<S>& params() const { return ps_; }
  // PyTorch-default init (Linear U(+-1/sqrt(fan_in)), LayerNorm 1/0, b_g = cfg.gate_bias).
  void init(SplitMix64& rng) { ps_.init_default(rng); }

  // value [B]. A sample with no other agent pools to 0 (the reference divides by 0 and gives NaN).
  void forward(const Batch<S>& batch, std::vector<S>& value);
  // Backward of the last forward given dL/dvalue [B]; accumulates into params().grad. Optional input gradients
  // (overwritten, 0 at padding).
  void backward(const std::vector<S>& dvalue, std::vector<S>* dhost = nullptr, std::vector<S>* dother = nullptr);

  struct Cache;

 private:
  CriticConfig cfg_;
  ParamSet<S> ps_;
  std::unique_ptr<Cache> cache_;
};

extern template class Critic<float>;
extern template class Critic<double>;

}  // namespace casrl::snn
