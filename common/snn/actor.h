#pragma once
// The CASRL spiking actor: SpikeGTr encoder (IF neurons, causal spiking self-attention, two spiking gates,
// SpikeMLP) + accumulate-to-fire (ATF) + LIF head, T time steps (README §4, spec §6.2).
// Training forward caches every step; backward is hand-written BPTT with surrogate gradients.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/rng.h"
#include "snn/batch.h"
#include "snn/config.h"
#include "snn/params.h"

namespace casrl::snn {

// Spikes of one layer summed over the batch, the T steps and the neurons at valid positions.
struct LayerSpikes {
  std::string layer;
  std::int64_t count = 0;
  std::int64_t slots = 0;  // (neuron, position, step) places counted; count / slots is the firing rate
  double rate() const { return slots > 0 ? static_cast<double>(count) / static_cast<double>(slots) : 0.0; }
};

template <class S>
class Actor {
 public:
  explicit Actor(const ActorConfig& cfg);
  ~Actor();
  Actor(Actor&&) noexcept;
  Actor& operator=(Actor&&) noexcept;

  const ActorConfig& config() const { return cfg_; }
  ParamSet<S>& params() { return ps_; }
  const ParamSet<S>& params() const { return ps_; }
  // PyTorch-default init (U(+-1/sqrt(fan_in)), b_g = cfg.gate_bias) drawn from `rng`.
  void init(SplitMix64& rng) { ps_.init_default(rng); }

  // Training forward: logits [B, K] row-major (= output membrane after the last step). Caches for backward().
  void forward(const Batch<S>& batch, std::vector<S>& logits);
  // Backward of the last forward given dL/dlogits [B, K]. Accumulates into params().grad (call zero_grad first).
  // dhost [B, 4] / dother [P, 7] in the batch's row order (optional) receive the input gradients (overwritten).
  void backward(const std::vector<S>& dlogits, std::vector<S>* dhost = nullptr, std::vector<S>* dother = nullptr);

  // Spike counts of the last forward (layers emb, kv, q, att, a1, g1r, g1z, g1h, o1, m1, m2, g2r, g2z, g2h, o2,
  // atf, host, fc2).
  std::vector<LayerSpikes> spike_counts() const;

  // Per-step intermediate of the last forward in the fixture layout (README §8), padded to n_max positions with
  // zeros at padded positions and masked pairs: emb, kv, q, a1, o1, m1, m2, o2 [B, n_max, F]; att [B, H, n_max,
  // n_max]; atf_cur, atf, host, fc2, out_v [B, F]. Throws Error for an unknown name or n_max below a length.
  std::vector<S> intermediate(const std::string& name, int t, int n_max) const;

  struct Cache;

 private:
  ActorConfig cfg_;
  ParamSet<S> ps_;
  std::unique_ptr<Cache> cache_;
};

// Parameter names of the actor in fixture order ("actor.enc.embed.weight", ...).
std::vector<std::string> actor_param_names(const ActorConfig& cfg);

extern template class Actor<float>;
extern template class Actor<double>;

}  // namespace casrl::snn
