#pragma once
// The learner side of training, shared by `casrl train` (in process) and `casrl-learner` (over DDS): networks
// built from a TrainConfig with the run's init stream, the PPO learner, its random stream, and their
// checkpoint form. Also the config -> library conversions both sides of a run use (PPO constants, rollout).
#include <cstdint>
#include <memory>
#include <string>

#include "config/casrl.pb.h"
#include "core/rng.h"
#include "rl/learner.h"
#include "rl/rollout.h"

namespace casrl::rl {

PpoParams ppo_params(const config::TrainConfig& c);
// The rollout configuration of `worker_id` while collecting for update `update` (curriculum stage).
RolloutConfig rollout_config(const config::TrainConfig& c, std::int64_t update, std::uint32_t worker_id = 0);

// FNV-1a 64 of the actor and critic sections: what a weights sample must match to be loadable.
std::uint64_t net_hash(const config::TrainConfig& c);

// The configuration a resumed run continues with: the checkpoint's method, this invocation's run length
// (updates, checkpoint_every, threads). Warns when the two methods differ; `source` names the checkpoint.
config::TrainConfig resume_config(const config::Checkpoint& ck, const config::TrainConfig& invoked,
                                  const std::string& source);

class LearnerCore {
 public:
  // Builds freshly initialised networks (stream (seed, init)) and the learner.
  explicit LearnerCore(const config::TrainConfig& cfg);
  ~LearnerCore();

  // One PPO update over `memory` with the learning rate of update `u`.
  UpdateStats update(const ReplayMemory& memory, std::int64_t u);

  // Writes actor, critic, Adam and the learner stream into `ck` (the caller sets update, stats, config).
  void save(config::Checkpoint& ck) const;
  // A whole checkpoint: schema, this core's config, `update`, save(), `stats` with `wall_time_s`, creation time.
  config::Checkpoint checkpoint(std::int64_t update, const config::RunningStats& stats, double wall_time_s) const;
  // Restores what save() wrote; `source` names the file in errors.
  void restore(const config::Checkpoint& ck, const std::string& source);

  snn::ActorNet<float>& actor() { return *actor_; }
  snn::ValueNet<float>& critic() { return *critic_; }
  const config::TrainConfig& config() const { return cfg_; }

 private:
  config::TrainConfig cfg_;
  std::unique_ptr<snn::ActorNet<float>> actor_;
  std::unique_ptr<snn::ValueNet<float>> critic_;
  std::unique_ptr<Learner> learner_;
  SplitMix64 rng_{0};
};

}  // namespace casrl::rl
