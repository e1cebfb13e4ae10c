#pragma once
// Rollout core (spec §7.2): K scenarios stepped together; every learning agent acts with the shared policy
// (sampled actions, one batched forward over all environments), the others follow the policy mix; per-agent
// segments of up to T_train steps with bootstrapping go to an ExperienceSink. Episodes continue across segments
// and across updates. Every random draw comes from streams derived from (seed, worker, env, episode).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/rng.h"
#include "rl/experience.h"
#include "sim/baseline_policies.h"
#include "sim/observation.h"
#include "sim/scenario.h"
#include "sim/world.h"
#include "snn/net.h"

namespace casrl::rl {

struct RolloutConfig {
  int num_envs = 16;
  int t_train = 32;
  double gamma = 0.99;
  double gae_lambda = 0.95;
  sim::WorldConfig world;        // training: budget 2.5x, game over when the learning agents are done
  sim::ScenarioConfig scenario;  // agent counts, kinds, policy mix
  int max_others = 9;            // observed others (MAX_NUM_AGENTS - 1)
  std::uint64_t seed = 1;
  std::uint32_t worker_id = 0;
};

// Outcomes of learning agents' episodes that ended since the last take_stats().
struct EpisodeStats {
  std::int64_t agent_episodes = 0;
  std::int64_t goals = 0;
  std::int64_t collisions = 0;
  std::int64_t timeouts = 0;
  std::int64_t env_episodes = 0;
  double reward_sum = 0;  // summed over learning agents' finished episodes
  std::int64_t steps = 0;  // learning-agent decisions

  void add(const EpisodeStats& o);
  double goal_rate() const { return agent_episodes ? static_cast<double>(goals) / agent_episodes : 0.0; }
  double collision_rate() const { return agent_episodes ? static_cast<double>(collisions) / agent_episodes : 0.0; }
  double timeout_rate() const { return agent_episodes ? static_cast<double>(timeouts) / agent_episodes : 0.0; }
  double mean_reward() const { return agent_episodes ? reward_sum / static_cast<double>(agent_episodes) : 0.0; }
};

class RolloutCore {
 public:
  RolloutCore(const RolloutConfig& cfg, snn::ActorNet<float>& actor, snn::ValueNet<float>& critic);

  // One step of every environment. Finished segments are pushed to `sink`. Returns transitions pushed.
  int step(ExperienceSink& sink, double omega_g, std::int64_t policy_version);

  // Live changes: take effect when each environment starts its next episode.
  void set_scenario(const sim::ScenarioConfig& s) { cfg_.scenario = s; }
  void set_max_others(int m) { cfg_.max_others = m; }
  // New run seed: the scenario streams of the next episodes and the action streams derive from it.
  void set_seed(std::uint64_t seed);
  const RolloutConfig& config() const { return cfg_; }
  // The current episode of environment `env`: its world and every agent's role.
  const sim::World& world(std::size_t env) const { return envs_.at(env).world; }
  const std::vector<sim::AgentRole>& roles(std::size_t env) const { return envs_.at(env).roles; }
  bool greedy_learning(std::size_t env) const { return envs_.at(env).greedy_learning; }

  EpisodeStats take_stats();
  // Batch rows whose input and value came from a segment cut's s' instead of a new observation and evaluation.
  std::int64_t reused_inputs() const { return reused_inputs_; }

  // Exact state of every environment (worlds, roles, buffers, random streams) for checkpoints.
  std::string save_state() const;
  void load_state(const std::string& blob);

 private:
  // s' of a segment cut by length, observed and evaluated once for its bootstrap: the next step acts on it without
  // observing or evaluating it again, as long as the weights (policy version) and the sensing range are the same.
  // It never outlives a weight change, so a checkpoint (taken between an update and the next collection) need not
  // hold it.
  struct NextInput {
    bool valid = false;
    std::int64_t policy_version = 0;
    int max_others = 0;
    std::array<float, 4> host{};
    std::vector<float> rows;
    float value = 0;
  };
  struct AgentBuffer {
    std::vector<Transition> steps;
    double episode_reward = 0;
    bool finished = false;
    NextInput next;
  };
  struct Env {
    sim::World world;
    std::vector<sim::AgentRole> roles;
    bool greedy_learning = false;  // this episode's learning agents take the arg-max (and are trained on it)
    std::vector<AgentBuffer> buffers;
    std::int64_t episode = 0;
    SplitMix64 action_rng;
  };

  void reset_env(std::size_t e);
  void flush_segment(std::size_t e, std::size_t agent, float bootstrap, bool terminal, ExperienceSink& sink);
  // values_ for every row of batch_: the critic on the rows not reused from a NextInput.
  void evaluate_values(bool any_reused);

  RolloutConfig cfg_;
  snn::ActorNet<float>& actor_;
  snn::ValueNet<float>& critic_;
  std::vector<Env> envs_;
  sim::NonCooperativePolicy noncoop_;
  sim::StaticPolicy static_;
  EpisodeStats stats_;
  std::int64_t reused_inputs_ = 0;
  // Scratch reused every step.
  snn::Batch<float> batch_, critic_batch_;
  std::vector<float> logits_, values_, critic_values_;
  std::vector<char> reused_;  // per batch row: its input and value come from the agent's NextInput
  std::vector<std::pair<std::size_t, std::size_t>> who_;  // (env, agent) per batch row
  sim::RawObservation raw_;
};

}  // namespace casrl::rl
