#pragma once
// `casrl train` in one process: the rollout core feeds the replay memory in process, the learner core updates,
// new weights go back through an in-process WeightSource. Progress line, telemetry CSV, checkpoints (every N
// updates and on SIGINT/SIGTERM), exact resume.
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "config/casrl.pb.h"
#include "rl/rollout.h"
#include "rl/selection.h"
#include "rl/session.h"

namespace casrl::rl {

struct TrainOptions {
  std::filesystem::path run_dir;
  std::int64_t updates = -1;  // stop after this update count (< 0: config.updates)
  double minutes = 0;         // > 0: also stop after this wall time
  bool resume = false;        // continue from run_dir/checkpoint.ckpt
  // Start a new run from another run's checkpoint: its networks, Adam moments, update counter and statistics,
  // with this run's configuration (the method may change: A/B runs from one model). Episodes start afresh.
  std::filesystem::path init_from;
  // Validation-set selection: every select.every updates, score the actor on select.val_dir and keep the best
  // as RUN/best.ckpt (rl/selection.h).
  SelectionOptions select;
  bool progress = true;
  std::atomic<bool>* stop = nullptr;  // set asynchronously to stop after the current update (checkpoint written)
};

struct TrainSummary {
  std::int64_t updates = 0;  // update counter at the end
  std::int64_t samples = 0;
  double wall_s = 0;
  double eval_goal_rate_first = -1, eval_goal_rate_last = -1;
  double eval_reward_first = 0, eval_reward_last = 0;
  std::filesystem::path checkpoint;
};

// Fixed evaluation episodes: `episodes` training-distribution scenarios from a fixed stream (independent of
// training), every agent running the greedy learned policy. Returns (goal rate, mean reward) over agents.
struct EvalResult {
  double goal_rate = 0, collision_rate = 0, timeout_rate = 0, mean_reward = 0;
  std::int64_t agent_episodes = 0;
};
EvalResult evaluate_fixed(snn::ActorNet<float>& actor, const config::TrainConfig& cfg, int episodes,
                          std::int64_t update);

class Trainer {
 public:
  Trainer(config::TrainConfig cfg, TrainOptions opt);
  ~Trainer();
  TrainSummary run();

  static constexpr const char* kCheckpointName = rl::kCheckpointName;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Loads a checkpoint's actor for acting (evaluation, energy): the network and the configuration it came from.
struct LoadedActor {
  std::unique_ptr<snn::ActorNet<float>> actor;
  config::TrainConfig config;
  std::int64_t update = 0;
};
LoadedActor load_actor(const std::filesystem::path& checkpoint);

}  // namespace casrl::rl
