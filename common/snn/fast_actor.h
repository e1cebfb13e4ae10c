#pragma once
// Inference fast path of the spiking actor for acting (float, no gradients, no caches).
// Uses two exact properties of the forward pass: the attention map equals the causal mask (spec §6.3), so Q, K and
// the attention-map neurons are skipped and proj(u_i) is the running mean of proj(V_j); and layer inputs are binary
// spikes (or small integer counts), so W x is a sum of the selected rows of W^T. Every layer runs layer-major: all
// positions of all agents and all T steps in one product (snn/spike_product.h), then the neuron recurrence
// elementwise; gates whose z never fires in a row skip r and h (o = x exactly). Only the summation order differs
// from Actor<float>::forward (probabilities agree to ~1e-7); a row's result never depends on the rest of the batch.
#include <memory>
#include <utility>
#include <vector>

#include "snn/batch.h"
#include "snn/config.h"
#include "snn/params.h"

namespace casrl::snn {

class FastActor {
 public:
  // Which product kernel runs: kAuto chooses per layer by the measured density of its input (dense 0/1 GEMM at or
  // above kDenseDensity, rows of the active inputs below); kSparse / kDense force one. All three give the same
  // bits (snn/spike_product.h), so the choice is about speed only.
  enum class Mode { kAuto, kSparse, kDense };

  explicit FastActor(const ActorConfig& cfg, Mode mode = Mode::kAuto);
  ~FastActor();
  FastActor(FastActor&&) noexcept;
  FastActor& operator=(FastActor&&) noexcept;

  // Copies (and transposes) the weights of an actor parameter set; call again after every optimiser step.
  void load(const ParamSet<float>& params);

  // logits [B, K] row-major.
  void logits(const Batch<float>& batch, std::vector<float>& out);
  // softmax of logits, [B, K].
  void probs(const Batch<float>& batch, std::vector<float>& out);

  const ActorConfig& config() const { return cfg_; }
  // How many products ran on the dense and on the sparse kernel so far (tests, profiling).
  std::pair<long long, long long> kernel_calls() const;

  struct Impl;

 private:
  ActorConfig cfg_;
  Mode mode_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace casrl::snn
