#pragma once
// The one interface every way of choosing actions implements: ORCA, non-cooperative, static and the learned
// spiking policy are all Policies. decide() is phase one of a step: it reads the old state only.
#include <span>
#include <string>
#include <vector>

#include "sim/action.h"
#include "sim/world.h"

namespace casrl::sim {

class Policy {
 public:
  virtual ~Policy() = default;
  virtual std::string name() const = 0;
  // Called after World::reset, before the first decide of an episode.
  virtual void reset(const World& world) { (void)world; }
  // Actions for `agents` (all not done) from the world's current state; actions[k] is for agents[k].
  virtual void decide(const World& world, std::span<const int> agents, std::span<Action> actions) = 0;
};

// Runs one full step: phase one asks every agent's policy (agents grouped by policy, so a batched policy
// sees all its agents at once), phase two commits through World::step. Returns game over.
class Stepper {
 public:
  bool step(World& world, std::span<Policy* const> policy_of_agent, double omega_g);
  const std::vector<Action>& actions() const { return actions_; }

 private:
  std::vector<Action> actions_;
  std::vector<Action> group_actions_;
  std::vector<int> group_;
  std::vector<Policy*> seen_;
};

}  // namespace casrl::sim
