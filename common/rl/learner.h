#pragma once
// Learner core (spec §7.3): advantage normalisation over the memory, E epochs of PPO over the whole memory
// (or minibatches), clipped surrogate + value + entropy, global gradient clip over actor + critic, one Adam.
// With threads > 1 every batch is split (by cost: positions + 1 per sample) across replicas of the networks run by
// a WorkerPool the learner owns, and the gradients are summed (the same mathematics; summation order differs from
// threads = 1, deterministic for a given thread count). A part that throws is rethrown after every part finished.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/rng.h"
#include "core/worker_pool.h"
#include "rl/experience.h"
#include "snn/net.h"
#include "snn/ppo.h"

namespace casrl::rl {

struct PpoParams {
  int epochs = 10;
  int minibatch_size = 0;  // 0: the whole memory per epoch (the reference)
  double clip = 0.2;
  double value_coef = 1.0;
  double max_grad_norm = 0.5;
  double adam_beta1 = 0.9, adam_beta2 = 0.999, adam_eps = 1e-8;
};

// What the schedules give one update (config ppo.lr, ppo.entropy).
struct UpdateRates {
  double lr = 1e-4;
  double entropy_coef = 0.02;
};

struct UpdateStats {
  double policy_loss = 0, value_loss = 0, entropy = 0, total_loss = 0;
  double approx_kl = 0;   // mean(old_logp - new_logp), averaged over epochs
  double clip_frac = 0;   // share of |ratio - 1| > clip
  double grad_norm = 0;   // before clipping, mean over steps
  double adv_mean = 0, adv_std = 0;
  std::int64_t samples = 0;
  std::vector<snn::LayerSpikes> spikes;  // of the last forward
};

class Learner {
 public:
  // `make_replica` builds an extra (actor, critic) pair for worker threads.
  Learner(snn::ActorNet<float>& actor, snn::ValueNet<float>& critic, const PpoParams& params, int threads,
          const std::string& encoder, const snn::ActorConfig& actor_cfg, const std::string& critic_kind,
          const snn::CriticConfig& critic_cfg);
  ~Learner();

  UpdateStats update(const ReplayMemory& memory, const UpdateRates& rates, SplitMix64& rng);

  snn::Adam<float>& adam() { return adam_; }

 private:
  struct Replica;
  // Gradients of the PPO loss on batch rows [begin, end) of `idx`, scaled by (end - begin) / total.
  void grad_part(snn::ActorNet<float>& actor, snn::ValueNet<float>& critic, const ReplayMemory& memory,
                 const std::vector<std::size_t>& idx, std::size_t begin, std::size_t end, std::size_t total,
                 double adv_mean, double adv_std, double entropy_coef, snn::Batch<float>& batch, UpdateStats& acc);

  // Cut points of [b0, b1) into at most `parts` runs of about equal cost.
  static std::vector<std::size_t> split_by_cost(const ReplayMemory& memory, const std::vector<std::size_t>& idx,
                                                std::size_t b0, std::size_t b1, std::size_t parts);

  snn::ActorNet<float>& actor_;
  snn::ValueNet<float>& critic_;
  PpoParams p_;
  snn::Adam<float> adam_;
  std::vector<std::unique_ptr<Replica>> replicas_;
  std::vector<snn::Batch<float>> part_batches_;  // one per part: the input gathered from the memory, reused
  std::unique_ptr<WorkerPool> pool_;  // last: its threads stop before anything they use goes
};

}  // namespace casrl::rl
