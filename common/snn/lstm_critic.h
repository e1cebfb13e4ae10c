#pragma once
// LSTMCritic (spec §6.6, the reference code's default critic, kind "lstm"): PyTorch LSTM(7 -> hidden) from the
// zero state over the valid rows, the output after row n'-1 with n' = clip(n, 1, ...), ReLU(Linear hidden -> C1),
// concat [host (4, raw) ; C1], ReLU(Linear 4 + C1 -> C2), Linear(C2 -> 1). Hand-written backward, float and double.
#include <memory>
#include <string>
#include <vector>

#include "snn/config.h"
#include "snn/net.h"

namespace casrl::snn {

struct LstmCriticConfig {
  int hidden = 256;  // LSTM width
  int fc1 = 256;     // C1
  int fc2 = 128;     // C2
};

// From the shared critic configuration: hidden := fc1 (the reference's LSTMCritic has hidden = fc1 = 256; CriticConfig
// has no LSTM field), fc1, fc2 as given. The paper preset gives 256/256/128 (370,689 parameters).
LstmCriticConfig lstm_critic_config(const CriticConfig& c);

// n = 0: the reference clips the readout index to 1 and reads the output after one padding row; here that row is the
// reference's normalised padding row (spec §1.7), so the value never depends on the batch's padding values.
template <class S>
class LstmCritic final : public ValueNet<S> {
 public:
  explicit LstmCritic(const LstmCriticConfig& cfg);
  ~LstmCritic() override;
  std::string kind() const override { return "lstm"; }
  const LstmCriticConfig& config() const { return cfg_; }
  ParamSet<S>& params() override { return ps_; }
  const ParamSet<S>& params() const override { return ps_; }
  void forward(const Batch<S>& batch, std::vector<S>& value) override;  // [B]
  void backward(const std::vector<S>& dvalue) override { backward_inputs(dvalue, nullptr, nullptr); }
  // Accumulates parameter gradients given dL/dvalue [B]; optional input gradients (overwritten, 0 at padding).
  void backward_inputs(const std::vector<S>& dvalue, std::vector<S>* dhost, std::vector<S>* dother);
  struct Impl;

 private:
  LstmCriticConfig cfg_;
  ParamSet<S> ps_;
  std::unique_ptr<Impl> impl_;
};

extern template class LstmCritic<float>;
extern template class LstmCritic<double>;

}  // namespace casrl::snn
