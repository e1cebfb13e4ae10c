#pragma once
// Scripted policies of spec §1.8.
#include <memory>

#include "orca/orca.h"
#include "sim/policy.h"

namespace casrl::sim {

// Turns at once to face its goal and drives at v_pref, ignoring everyone: action [v_pref, -phi].
class NonCooperativePolicy final : public Policy {
 public:
  std::string name() const override { return "noncoop"; }
  void decide(const World& world, std::span<const int> agents, std::span<Action> actions) override;
};

// "Zero velocity": its goal becomes its start, so after one step it is at its goal, frozen and immune to
// collision flags, but still a solid obstacle.
class StaticPolicy final : public Policy {
 public:
  std::string name() const override { return "static"; }
  void decide(const World& world, std::span<const int> agents, std::span<Action> actions) override;
};

// ORCA (van den Berg et al. 2011) driven with the gym protocol of spec §1.8 / §1.10: every agent (done ones
// included) copied into the solver in float32, radius x1.05, velocity re-synced from the world each step,
// 5 s horizon, and stop-and-turn when the heading change exceeds pi/6.
struct OrcaPolicyConfig {
  double time_horizon_s = 5.0;
  double radius_inflation = 1.05;
  double max_turn_rad = 0.5235987755982988;  // pi/6
  // Solver arithmetic. float32 repeats RVO2's float computation (bit-exact on the RVO2 fixture) and
  // agrees better with the published per-case ORCA results; float64 is kept for comparison.
  orca::Precision precision = orca::Precision::kFloat32;
};
std::unique_ptr<Policy> make_orca_policy(const OrcaPolicyConfig& cfg = {});

}  // namespace casrl::sim
