#pragma once
// Draws one evaluated case as an SVG picture: starts and goals, paths, discs at regular times, collisions.
#include <string>

#include "eval/harness.h"

namespace casrl::eval {

struct SvgOptions {
  double disc_every_s = 2.0;  // draw every agent's disc this often along its path
  double dt_s = 0.2;
  std::string title;
};

std::string render_case_svg(const Trajectory& traj, const CaseRecord& record, const SvgOptions& opt);

}  // namespace casrl::eval
