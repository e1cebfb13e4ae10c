#include "sim/policy.h"

#include <algorithm>

namespace casrl::sim {

bool Stepper::step(World& world, std::span<Policy* const> policy_of_agent, double omega_g) {
  const int n = world.num_agents();
  actions_.assign(static_cast<std::size_t>(n), Action{});
  seen_.clear();
  for (int i = 0; i < n; ++i) {
    Policy* p = policy_of_agent[static_cast<std::size_t>(i)];
    if (world.agent(i).done || std::find(seen_.begin(), seen_.end(), p) != seen_.end()) continue;
    seen_.push_back(p);
    group_.clear();
    for (int j = i; j < n; ++j) {
      if (policy_of_agent[static_cast<std::size_t>(j)] == p && !world.agent(j).done) group_.push_back(j);
    }
    group_actions_.assign(group_.size(), Action{});
    p->decide(world, group_, group_actions_);
    for (std::size_t k = 0; k < group_.size(); ++k) {
      actions_[static_cast<std::size_t>(group_[k])] = group_actions_[k];
    }
  }
  return world.step(actions_, omega_g);
}

}  // namespace casrl::sim
