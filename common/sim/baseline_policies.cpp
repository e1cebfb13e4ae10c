#include "sim/baseline_policies.h"

namespace casrl::sim {

void NonCooperativePolicy::decide(const World& world, std::span<const int> agents, std::span<Action> actions) {
  for (std::size_t k = 0; k < agents.size(); ++k) {
    const Agent& a = world.agent(agents[k]);
    actions[k] = Action{a.pref_speed_mps, -a.heading_ego_rad, false};
  }
}

void StaticPolicy::decide(const World& world, std::span<const int> agents, std::span<Action> actions) {
  (void)world;
  for (std::size_t k = 0; k < agents.size(); ++k) actions[k] = Action{0.0, 0.0, true};
}

}  // namespace casrl::sim
