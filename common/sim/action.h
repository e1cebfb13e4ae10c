#pragma once
// The 11 discrete actions of spec §4: (speed fraction of v_pref, heading change per step in rad).
#include <array>
#include <numbers>

namespace casrl::sim {

// What an agent executes in one step. The world rounds both fields to float32 before moving (spec 1.11.1).
struct Action {
  double speed_mps = 0.0;
  double dheading_rad = 0.0;  // heading change applied before the translation (not an angular speed)
  bool goal_here = false;     // static policy: the goal becomes the current position before the move
};

struct DiscreteAction {
  double speed_fraction;
  double dheading_rad;
};

inline constexpr int kNumActions = 11;

// Values as the reference builds them from its grid (+pi/12 carries the grid's rounding).
inline constexpr std::array<DiscreteAction, kNumActions> kActionTable = {{
    {1.0, -std::numbers::pi / 6},
    {1.0, -std::numbers::pi / 12},
    {1.0, 0.0},
    {1.0, 0.26179938779914946},
    {1.0, std::numbers::pi / 6},
    {0.5, -std::numbers::pi / 6},
    {0.5, 0.0},
    {0.5, std::numbers::pi / 6},
    {0.0, -std::numbers::pi / 6},
    {0.0, 0.0},
    {0.0, std::numbers::pi / 6},
}};

inline Action action_from_id(int id, double pref_speed_mps) {
  const auto& a = kActionTable.at(static_cast<std::size_t>(id));
  return Action{pref_speed_mps * a.speed_fraction, a.dheading_rad, false};
}

}  // namespace casrl::sim
