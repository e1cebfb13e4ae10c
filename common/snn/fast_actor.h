#pragma once
// Inference fast path of the spiking actor for acting (float, no gradients, no caches).
// Uses two exact properties of the forward pass: the attention map equals the causal mask (spec §6.3), so Q, K and
// the attention-map neurons are skipped and u[i] is the running mean of the V spikes; and layer inputs are binary
// spikes (or small integer counts), so W x is a sum of the selected rows of W^T. Only the summation order differs
// from Actor<float>::forward (probabilities agree to ~1e-7).
#include <memory>
#include <vector>

#include "snn/batch.h"
#include "snn/config.h"
#include "snn/params.h"

namespace casrl::snn {

class FastActor {
 public:
  // kSparse: row sums per position (best for one decision and for wide layers). kDense: the training forward's
  // batched GEMMs (bitwise equal to Actor<float>::forward; best for many positions at narrow widths).
  // kAuto picks dense when there are >= 32 valid positions and emb <= 128 (measured: cpu preset, 90 positions,
  // dense 0.73 ms vs sparse 0.89 ms; paper preset sparse wins at every batch size tried).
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

  struct Impl;

 private:
  ActorConfig cfg_;
  Mode mode_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace casrl::snn
