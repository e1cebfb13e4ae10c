#pragma once
// Policy utilities, the PPO objective (dppo/train.py form, README §6), Adam and global-norm gradient clipping.
#include <cstdint>
#include <vector>

#include "core/rng.h"
#include "snn/params.h"

namespace casrl::snn {

// Row-wise over [B, K] row-major logits.
template <class S>
std::vector<S> log_softmax(const std::vector<S>& logits, int K);
template <class S>
std::vector<S> softmax(const std::vector<S>& logits, int K);
// Entropy -sum p log p of each row, [B].
template <class S>
std::vector<S> entropy(const std::vector<S>& logits, int K);
// Draws an action from probabilities `probs` [K] with one uniform from `rng` (inverse CDF).
template <class S>
int sample_categorical(const S* probs, int K, SplitMix64& rng);
template <class S>
int argmax(const S* v, int K);

struct PpoCoefs {
  double clip = 0.2;
  double value_coef = 1.0;  // spec §7.1 default; the fixture uses 20
  double entropy_coef = 0.02;
};

template <class S>
struct PpoResult {
  std::vector<S> ratio;  // [B]
  S policy_loss{}, value_loss{}, entropy{}, total{};
  std::vector<S> grad_logits;  // [B, K] d total / d logits
  std::vector<S> grad_value;   // [B]    d total / d value
};

// total = -mean(min(r A, clamp(r, 1-clip, 1+clip) A)) + value_coef mean((V-R)^2) - entropy_coef mean(H),
// r = exp(log_softmax(logits)[a] - old_logp).
template <class S>
PpoResult<S> ppo_objective(const std::vector<S>& logits, int K, const std::vector<int>& actions,
                           const std::vector<S>& old_logp, const std::vector<S>& adv, const std::vector<S>& ret,
                           const std::vector<S>& value, const PpoCoefs& coefs);

// PyTorch Adam (no weight decay) over the trainable tensors of several parameter sets.
template <class S>
class Adam {
 public:
  explicit Adam(double lr = 1e-4, double beta1 = 0.9, double beta2 = 0.999, double eps = 1e-8)
      : lr_(lr), b1_(beta1), b2_(beta2), eps_(eps) {}
  // One step on every trainable tensor of `sets` (the same sets, in the same order, at every call).
  void step(const std::vector<ParamSet<S>*>& sets);
  void set_lr(double lr) { lr_ = lr; }
  double lr() const { return lr_; }
  std::int64_t steps() const { return t_; }
  // Optimiser state for checkpoints: step count and the moments per trainable tensor, in iteration order.
  const std::vector<std::vector<S>>& first_moments() const { return m_; }
  const std::vector<std::vector<S>>& second_moments() const { return v_; }
  void set_state(std::int64_t t, std::vector<std::vector<S>> m, std::vector<std::vector<S>> v) {
    t_ = t;
    m_ = std::move(m);
    v_ = std::move(v);
  }

 private:
  double lr_, b1_, b2_, eps_;
  std::int64_t t_ = 0;
  std::vector<std::vector<S>> m_, v_;  // per trainable tensor, in iteration order
};

// Global L2 norm of the trainable gradients of `sets`; scales them by max_norm / (norm + 1e-6) when that is < 1
// (torch.nn.utils.clip_grad_norm_). Returns the norm before clipping.
template <class S>
double clip_grad_norm(const std::vector<ParamSet<S>*>& sets, double max_norm);

}  // namespace casrl::snn
