#pragma once
// Test helper: an agent facing its goal, at rest (the evaluation set-up).
#include <cmath>

#include "sim/world.h"

namespace casrl::testing {

inline sim::AgentSpec agent(double sx, double sy, double gx, double gy, double radius_m = 0.5,
                            double pref_speed_mps = 1.0, bool learning = true) {
  sim::AgentSpec a;
  a.start_x = sx;
  a.start_y = sy;
  a.goal_x = gx;
  a.goal_y = gy;
  a.radius_m = radius_m;
  a.pref_speed_mps = pref_speed_mps;
  a.heading_rad = std::atan2(gy - sy, gx - sx);
  a.learning = learning;
  return a;
}

}  // namespace casrl::testing
