#include "eval/svg.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace casrl::eval {

namespace {

std::string color(std::size_t i, std::size_t n) {
  const double hue = 360.0 * static_cast<double>(i) / static_cast<double>(std::max<std::size_t>(n, 1));
  return fmt::format("hsl({:.0f},70%,42%)", hue);
}

}  // namespace

std::string render_case_svg(const Trajectory& traj, const CaseRecord& rec, const SvgOptions& opt) {
  const std::size_t n = traj.agents.size();
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  auto grow = [&](double x, double y, double r) {
    x0 = std::min(x0, x - r);
    x1 = std::max(x1, x + r);
    y0 = std::min(y0, y - r);
    y1 = std::max(y1, y + r);
  };
  for (std::size_t i = 0; i < n; ++i) {
    grow(traj.agents[i].goal_x, traj.agents[i].goal_y, traj.agents[i].radius_m);
    for (std::size_t s = 0; s < traj.x.size(); ++s) grow(traj.x[s][i], traj.y[s][i], traj.agents[i].radius_m);
  }
  const double margin = 0.6;
  x0 -= margin;
  y0 -= margin;
  x1 += margin;
  y1 += margin;
  const double w = x1 - x0;
  const double h = y1 - y0;
  const double px_per_m = 700.0 / std::max(w, h);
  const double header_m = 60.0 / px_per_m;
  // World y points up; SVG y points down: flip with a group transform.
  std::string s = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0f}\" height=\"{:.0f}\" viewBox=\"{:.4f} {:.4f} {:.4f} {:.4f}\">\n",
      w * px_per_m, (h + header_m) * px_per_m, x0, -y1 - header_m, w, h + header_m);
  const double stroke = 1.5 / px_per_m;
  const double font = 14.0 / px_per_m;
  s += fmt::format("<rect x=\"{:.4f}\" y=\"{:.4f}\" width=\"{:.4f}\" height=\"{:.4f}\" fill=\"white\"/>\n", x0,
                   -y1 - header_m, w, h + header_m);
  // Grid every metre.
  s += fmt::format("<g stroke=\"#e6e6e6\" stroke-width=\"{:.4f}\">\n", stroke * 0.6);
  for (double gx = std::ceil(x0); gx <= x1; gx += 1.0) {
    s += fmt::format("<line x1=\"{:.3f}\" y1=\"{:.3f}\" x2=\"{:.3f}\" y2=\"{:.3f}\"/>\n", gx, -y1, gx, -y0);
  }
  for (double gy = std::ceil(y0); gy <= y1; gy += 1.0) {
    s += fmt::format("<line x1=\"{:.3f}\" y1=\"{:.3f}\" x2=\"{:.3f}\" y2=\"{:.3f}\"/>\n", x0, -gy, x1, -gy);
  }
  s += "</g>\n";
  const std::string title = opt.title.empty() ? fmt::format("case {}", rec.case_index) : opt.title;
  s += fmt::format(
      "<text x=\"{:.4f}\" y=\"{:.4f}\" font-family=\"sans-serif\" font-size=\"{:.4f}\">{} | {} agents | {} "
      "after {} steps ({:.1f} s)</text>\n",
      x0 + 0.2, -y1 - header_m * 0.6, font, title, n, rec.outcome(), rec.steps, rec.steps * opt.dt_s);
  s += fmt::format(
      "<text x=\"{:.4f}\" y=\"{:.4f}\" font-family=\"sans-serif\" font-size=\"{:.4f}\" fill=\"#555\">"
      "discs every {:.1f} s (strong: final position), numbers at the starts, + in dashed circle = goal, "
      "red X = collision</text>\n",
      x0 + 0.2, -y1 - header_m * 0.2, font * 0.9, opt.disc_every_s);
  s += "<g transform=\"scale(1,-1)\">\n";
  const int every = std::max(1, static_cast<int>(std::lround(opt.disc_every_s / opt.dt_s)));
  for (std::size_t i = 0; i < n; ++i) {
    const std::string c = color(i, n);
    const auto& a = traj.agents[i];
    // Goal: a cross inside a dashed goal-tolerance circle.
    const double g = 0.25;
    s += fmt::format(
        "<circle cx=\"{:.4f}\" cy=\"{:.4f}\" r=\"0.2\" fill=\"none\" stroke=\"{}\" stroke-width=\"{:.4f}\" "
        "stroke-dasharray=\"{:.4f}\"/>\n",
        a.goal_x, a.goal_y, c, stroke, stroke * 3);
    s += fmt::format(
        "<path d=\"M{:.4f},{:.4f}L{:.4f},{:.4f}M{:.4f},{:.4f}L{:.4f},{:.4f}\" stroke=\"{}\" stroke-width=\"{:.4f}\"/>\n",
        a.goal_x - g, a.goal_y, a.goal_x + g, a.goal_y, a.goal_x, a.goal_y - g, a.goal_x, a.goal_y + g, c,
        stroke * 1.5);
    // Path.
    s += fmt::format("<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"{:.4f}\" points=\"", c, stroke * 1.5);
    for (std::size_t k = 0; k < traj.x.size(); ++k) s += fmt::format("{:.4f},{:.4f} ", traj.x[k][i], traj.y[k][i]);
    s += "\"/>\n";
    // Discs at regular times (faint), start and end (stronger).
    const std::size_t last = traj.x.size() - 1;
    for (std::size_t k = 0; k <= last; k += static_cast<std::size_t>(every)) {
      s += fmt::format(
          "<circle cx=\"{:.4f}\" cy=\"{:.4f}\" r=\"{:.4f}\" fill=\"{}\" fill-opacity=\"0.10\" stroke=\"{}\" "
          "stroke-opacity=\"0.45\" stroke-width=\"{:.4f}\"/>\n",
          traj.x[k][i], traj.y[k][i], a.radius_m, c, c, stroke * 0.7);
    }
    s += fmt::format(
        "<circle cx=\"{:.4f}\" cy=\"{:.4f}\" r=\"{:.4f}\" fill=\"{}\" fill-opacity=\"0.35\" stroke=\"{}\" "
        "stroke-width=\"{:.4f}\"/>\n",
        traj.x[last][i], traj.y[last][i], a.radius_m, c, c, stroke);
    if (traj.collision_step[i] >= 0) {
      const auto k = static_cast<std::size_t>(traj.collision_step[i]);
      const double cx = traj.x[k][i];
      const double cy = traj.y[k][i];
      const double r = a.radius_m * 0.6;
      s += fmt::format(
          "<path d=\"M{:.4f},{:.4f}L{:.4f},{:.4f}M{:.4f},{:.4f}L{:.4f},{:.4f}\" stroke=\"red\" stroke-width=\"{:.4f}\"/>\n",
          cx - r, cy - r, cx + r, cy + r, cx - r, cy + r, cx + r, cy - r, stroke * 3);
    }
  }
  s += "</g>\n";
  // Agent numbers at the starts (outside the flipped group so the text is upright).
  for (std::size_t i = 0; i < n; ++i) {
    s += fmt::format(
        "<text x=\"{:.4f}\" y=\"{:.4f}\" font-family=\"sans-serif\" font-size=\"{:.4f}\" text-anchor=\"middle\" "
        "dominant-baseline=\"central\" fill=\"{}\">{}</text>\n",
        traj.x[0][i], -traj.y[0][i], font, color(i, n), i);
  }
  s += "</svg>\n";
  return s;
}

}  // namespace casrl::eval
