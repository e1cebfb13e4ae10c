#pragma once
// The learned policy as a sim::Policy: every agent it controls is observed, normalised and put into one batch;
// the actor's fast inference path gives the logits; actions are arg-max (evaluation) or sampled.
#include <memory>

#include "config/casrl.pb.h"
#include "core/rng.h"
#include "sim/observation.h"
#include "sim/policy.h"
#include "snn/net.h"

namespace casrl::rl {

struct SnnPolicyOptions {
  bool greedy = true;          // evaluation takes the arg-max (spec §2.2)
  int max_others = 0;          // observed others; 0: every other agent (unlimited sensing, evaluation)
  sim::NormPrecision norm = sim::NormPrecision::kEval;
  // Sampling (!greedy): each episode draws from make_stream(seed, {key of its start}), so a case's actions do not
  // depend on which thread or in which order it runs.
  std::uint64_t seed = 0;
  bool record_probabilities = false;  // keep each agent's last action probabilities (casrl eval --explain-stuck)
};

class SnnPolicy final : public sim::Policy {
 public:
  // Shares `actor` (not owned); it must outlive the policy.
  SnnPolicy(snn::ActorNet<float>& actor, const SnnPolicyOptions& opt);
  // Owns its actor.
  SnnPolicy(std::unique_ptr<snn::ActorNet<float>> actor, const SnnPolicyOptions& opt);

  std::string name() const override { return "snn:" + actor_->encoder(); }
  void reset(const sim::World& world) override;
  void decide(const sim::World& world, std::span<const int> agents, std::span<sim::Action> actions) override;
  // With record_probabilities: the action probabilities of `agent`'s last decision this episode (empty if none).
  const std::vector<float>& last_probabilities(int agent) const;

 private:
  std::unique_ptr<snn::ActorNet<float>> owned_;
  snn::ActorNet<float>* actor_;
  SnnPolicyOptions opt_;
  SplitMix64 rng_;
  snn::Batch<float> batch_;
  std::vector<float> logits_;
  sim::RawObservation raw_;
  std::vector<std::vector<float>> last_probs_;  // [agent][action], with record_probabilities
};

// An evaluation policy (by default greedy, evaluation normalisation, every other agent observed) that acts with
// its own copy of `actor` (built from `cfg`'s architecture): one per evaluation thread, for `casrl eval --policy
// ckpt:` and the validation selection of `casrl train --select-on`.
std::unique_ptr<SnnPolicy> make_eval_policy(const snn::ActorNet<float>& actor, const config::TrainConfig& cfg,
                                            const SnnPolicyOptions& opt = {});

// A key of an episode's start (every agent's position, goal, radius and speed), for per-episode streams.
std::uint64_t start_key(const sim::World& world);

}  // namespace casrl::rl
