// ORCA (van den Berg et al. 2011), written from the paper. Section numbers refer to the paper:
// §4 builds the half-plane ORCA^tau_{A|B} from the truncated velocity obstacle, §5.2 solves the 2-D linear
// program, §5.3 the 3-D program used when the 2-D one is infeasible.
#include "orca/orca.h"

#include <algorithm>
#include <cassert>

namespace casrl::orca {
namespace {

// Below this, two line directions count as parallel (same value as RVO2, so degenerate cases agree).
constexpr double kParallelEps = 1e-5;

struct HalfPlaneDelta {
  Vec2 direction;  // unit direction of the ORCA line (permitted side on the left)
  Vec2 u;          // smallest change of the relative velocity that leaves the velocity obstacle
};

// §4: for relative position p = p_b - p_a and relative velocity v = v_a - v_b, find u (the vector from
// v to the closest point on the boundary of VO^tau) and the outward normal n of that boundary.
// The ORCA line direction is n rotated clockwise, so that the side reached by v + u is on the left.
// `legs_tie` reports whether the leg choice was decided by an exact zero determinant, in which case
// the neighbour's line is not the exact mirror image and must be computed on its own.
inline HalfPlaneDelta vo_delta(Vec2 rel_pos, Vec2 rel_vel, double combined_radius_m, double inv_tau,
                               double inv_dt, bool& legs_tie) {
  legs_tie = false;
  const double dist_sq = norm_sq(rel_pos);
  const double r_sq = combined_radius_m * combined_radius_m;
  HalfPlaneDelta out;
  if (dist_sq > r_sq) {
    // Not colliding: VO^tau is the cone of the disc (p, r) cut off by the disc (p/tau, r/tau).
    const Vec2 w = rel_vel - inv_tau * rel_pos;  // from the cut-off centre to v
    const double w_sq = norm_sq(w);
    const double w_dot_p = dot(w, rel_pos);
    // v projects onto the cut-off arc iff w points back towards the apex and lies inside the angle
    // the legs make (cos^2 between w and -p exceeds r^2/|p|^2); compared without division or sqrt.
    if (w_dot_p < 0.0 && w_dot_p * w_dot_p > r_sq * w_sq) {
      const double w_len = std::sqrt(w_sq);
      const Vec2 n = w / w_len;
      out.direction = {n.y, -n.x};
      out.u = (combined_radius_m * inv_tau - w_len) * n;
    } else {
      // Project on the nearer leg. The legs are the tangents from the origin to the disc (p, r);
      // leg_len = distance from the origin to the tangent point.
      const double leg_len = std::sqrt(dist_sq - r_sq);
      const double side = det(rel_pos, w);
      legs_tie = side == 0.0;
      if (side > 0.0) {
        // Left leg: p rotated counter-clockwise by the half-angle, scaled to unit length.
        out.direction = Vec2{rel_pos.x * leg_len - rel_pos.y * combined_radius_m,
                             rel_pos.x * combined_radius_m + rel_pos.y * leg_len} /
                        dist_sq;
      } else {
        // Right leg, pointing back towards the origin so the permitted side stays on the left.
        out.direction = -Vec2{rel_pos.x * leg_len + rel_pos.y * combined_radius_m,
                              -rel_pos.x * combined_radius_m + rel_pos.y * leg_len} /
                        dist_sq;
      }
      out.u = dot(rel_vel, out.direction) * out.direction - rel_vel;
    }
  } else {
    // Already overlapping: resolve the overlap within one time step, i.e. leave the disc
    // (p/dt, r/dt) (the cut-off circle with tau replaced by dt).
    const Vec2 w = rel_vel - inv_dt * rel_pos;
    const double w_sq = norm_sq(w);
    Vec2 n;
    double w_len = 0.0;
    if (w_sq > 0.0) {
      w_len = std::sqrt(w_sq);
      n = w / w_len;
    } else if (dist_sq > 0.0) {
      // v sits exactly at the centre: every direction is equally near; choose separating.
      n = -rel_pos / std::sqrt(dist_sq);
    } else {
      n = {1.0, 0.0};  // coincident centres: any fixed direction (the neighbour gets the opposite)
    }
    out.direction = {n.y, -n.x};
    out.u = (combined_radius_m * inv_dt - w_len) * n;
  }
  return out;
}

// §5.2, one dimension: best point on line k within the disc and within lines[0..k).
// In direction mode, `target` is a unit direction to go furthest along instead of a point to approach.
bool solve_on_line(const Line* lines, std::size_t k, double max_speed, Vec2 target, bool direction_mode,
                   Vec2& result) {
  const Line& lk = lines[k];
  const double b = dot(lk.point, lk.direction);
  const double disc = b * b + max_speed * max_speed - norm_sq(lk.point);
  if (disc < 0.0) {
    return false;  // the line misses the max-speed disc
  }
  const double root = std::sqrt(disc);
  double t_lo = -b - root;
  double t_hi = -b + root;
  for (std::size_t i = 0; i < k; ++i) {
    const Line& li = lines[i];
    const double denom = det(lk.direction, li.direction);
    const double numer = det(li.direction, lk.point - li.point);
    if (std::fabs(denom) <= kParallelEps) {
      if (numer < 0.0) {
        return false;  // parallel and line k lies entirely outside half-plane i
      }
      continue;
    }
    const double t = numer / denom;
    if (denom >= 0.0) {
      t_hi = std::min(t_hi, t);
    } else {
      t_lo = std::max(t_lo, t);
    }
    if (t_lo > t_hi) {
      return false;
    }
  }
  double t;
  if (direction_mode) {
    t = dot(target, lk.direction) > 0.0 ? t_hi : t_lo;
  } else {
    t = std::clamp(dot(lk.direction, target - lk.point), t_lo, t_hi);
  }
  result = lk.point + t * lk.direction;
  return true;
}

// §5.2: incremental LP. Returns the index of the first line that made it infeasible, or `count`.
// On failure `result` holds the optimum of the lines before it.
std::size_t solve_2d(const Line* lines, std::size_t count, double max_speed, Vec2 target,
                     bool direction_mode, Vec2& result) {
  if (direction_mode) {
    result = target * max_speed;
  } else {
    const double t_sq = norm_sq(target);
    result = t_sq > max_speed * max_speed ? (target / std::sqrt(t_sq)) * max_speed : target;
  }
  for (std::size_t i = 0; i < count; ++i) {
    // Only a violated constraint moves the optimum, and then onto its line.
    if (det(lines[i].direction, lines[i].point - result) > 0.0) {
      const Vec2 kept = result;
      if (!solve_on_line(lines, i, max_speed, target, direction_mode, result)) {
        result = kept;
        return i;
      }
    }
  }
  return count;
}

// §5.3: minimise the largest violation d of any half-plane. Processing lines in order, whenever line i
// is violated by more than the current d, the optimum lies on the boundary of "line i pushed back by d",
// which (in the plane of equal violation of i and j) is bounded by the bisector lines of i and each j<i.
void solve_3d(const Line* lines, std::size_t count, std::size_t first_fail, double max_speed, Vec2& result,
              std::vector<Line>& projected) {
  double worst = 0.0;
  for (std::size_t i = first_fail; i < count; ++i) {
    const Line& li = lines[i];
    if (det(li.direction, li.point - result) <= worst) {
      continue;
    }
    projected.clear();
    for (std::size_t j = 0; j < i; ++j) {
      const Line& lj = lines[j];
      const double d = det(li.direction, lj.direction);
      Line pl;
      if (std::fabs(d) <= kParallelEps) {
        if (dot(li.direction, lj.direction) > 0.0) {
          continue;  // same orientation: equal violation of i bounds j as well
        }
        pl.point = 0.5 * (li.point + lj.point);  // opposite: the midline is the equal-violation set
      } else {
        pl.point = li.point + (det(lj.direction, li.point - lj.point) / d) * li.direction;
      }
      pl.direction = lj.direction - li.direction;
      pl.direction = pl.direction / norm(pl.direction);
      projected.push_back(pl);
    }
    const Vec2 kept = result;
    // Go as far as possible into half-plane i (its inward normal), subject to the bisectors.
    if (solve_2d(projected.data(), projected.size(), max_speed, Vec2{-li.direction.y, li.direction.x}, true,
                 result) < projected.size()) {
      result = kept;  // can only fail by round-off; the previous point is the best known
    }
    worst = det(li.direction, li.point - result);
  }
}

}  // namespace

void Workspace::reserve(std::size_t n_agents) {
  if (n_agents <= capacity_agents) {
    return;
  }
  pair_lines.resize(n_agents * n_agents);
  pair_dist_sq.resize(n_agents * n_agents);
  order.resize(n_agents);
  order_dist_sq.resize(n_agents);
  lines.resize(n_agents);
  projected.reserve(n_agents);
  capacity_agents = n_agents;
}

Line orca_line(const AgentState& a, const AgentState& b, double inv_tau, double inv_dt) {
  bool tie = false;
  const HalfPlaneDelta h =
      vo_delta(b.position - a.position, a.velocity - b.velocity, a.radius + b.radius, inv_tau, inv_dt, tie);
  // Reciprocity: each agent takes half of the change.
  return Line{a.velocity + 0.5 * h.u, h.direction};
}

Vec2 solve_lines(std::span<const Line> lines, double max_speed, Vec2 pref, std::vector<Line>& scratch) {
  Vec2 result;
  const std::size_t fail = solve_2d(lines.data(), lines.size(), max_speed, pref, false, result);
  if (fail < lines.size()) {
    solve_3d(lines.data(), lines.size(), fail, max_speed, result, scratch);
  }
  return result;
}

void compute_velocities(std::span<const AgentState> agents, const Params& p, std::span<Vec2> new_velocities,
                        Workspace& ws) {
  assert(new_velocities.size() == agents.size());
  const std::size_t n = agents.size();
  ws.reserve(n);
  const double inv_tau = 1.0 / p.time_horizon_s;
  const double inv_dt = 1.0 / p.time_step_s;
  const double range_sq = p.neighbor_dist_m * p.neighbor_dist_m;
  const std::size_t max_nb =
      p.max_neighbors < 0 ? (n > 0 ? n - 1 : 0) : std::min<std::size_t>(static_cast<std::size_t>(p.max_neighbors), n > 0 ? n - 1 : 0);

  // Each pair's two half-planes are mirror images (u_ba = -u_ab, direction_ba = -direction_ab), so the
  // square roots of every pair are taken once.
  if (max_nb > 0) {
    for (std::size_t a = 0; a < n; ++a) {
      const AgentState& sa = agents[a];
      for (std::size_t b = a + 1; b < n; ++b) {
        const AgentState& sb = agents[b];
        const Vec2 rel_pos = sb.position - sa.position;
        const double dist_sq = norm_sq(rel_pos);
        ws.pair_dist_sq[a * n + b] = dist_sq;
        ws.pair_dist_sq[b * n + a] = dist_sq;
        if (!(dist_sq < range_sq)) {
          continue;  // neither agent will consider the other
        }
        bool tie = false;
        const HalfPlaneDelta h =
            vo_delta(rel_pos, sa.velocity - sb.velocity, sa.radius + sb.radius, inv_tau, inv_dt, tie);
        const Vec2 half_u = 0.5 * h.u;
        ws.pair_lines[a * n + b] = Line{sa.velocity + half_u, h.direction};
        if (!tie) {
          ws.pair_lines[b * n + a] = Line{sb.velocity - half_u, -h.direction};
        } else {
          ws.pair_lines[b * n + a] = orca_line(sb, sa, inv_tau, inv_dt);
        }
      }
    }
  }

  for (std::size_t a = 0; a < n; ++a) {
    const AgentState& sa = agents[a];
    std::size_t count = 0;
    if (max_nb > 0) {
      // Keep the max_nb nearest within range, sorted by distance; later equals go after earlier ones.
      double limit_sq = range_sq;
      const double* dist_row = &ws.pair_dist_sq[a * n];
      for (std::size_t b = 0; b < n; ++b) {
        const double d = dist_row[b];
        if (b == a || !(d < limit_sq)) {
          continue;
        }
        std::size_t k = count < max_nb ? count++ : count - 1;
        while (k > 0 && d < ws.order_dist_sq[k - 1]) {
          ws.order_dist_sq[k] = ws.order_dist_sq[k - 1];
          ws.order[k] = ws.order[k - 1];
          --k;
        }
        ws.order_dist_sq[k] = d;
        ws.order[k] = static_cast<std::uint32_t>(b);
        if (count == max_nb) {
          limit_sq = ws.order_dist_sq[count - 1];
        }
      }
      const Line* row = &ws.pair_lines[a * n];
      for (std::size_t k = 0; k < count; ++k) {
        ws.lines[k] = row[ws.order[k]];
      }
    }
    new_velocities[a] =
        solve_lines(std::span<const Line>(ws.lines.data(), count), sa.max_speed, sa.pref_velocity, ws.projected);
  }
}

}  // namespace casrl::orca
