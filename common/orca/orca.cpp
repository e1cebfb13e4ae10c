// ORCA (van den Berg et al. 2011), written from the paper. Section numbers refer to the paper:
// §4 builds the half-plane ORCA^tau_{A|B} from the truncated velocity obstacle, §5.2 solves the 2-D linear
// program, §5.3 the 3-D program used when the 2-D one is infeasible.
//
// Everything is written in the scalar type T, with T-typed constants only, so the float instantiation
// never widens to double (-Wdouble-promotion would flag it) and rounds after every operation like RVO2.
#include "orca/orca.h"

#include <algorithm>
#include <cassert>

namespace casrl::orca {
namespace {

// Below this, two line directions count as parallel (same value as RVO2, so degenerate cases agree).
template <class T>
constexpr T kParallelEps = static_cast<T>(1e-5);

template <class T>
struct HalfPlaneDelta {
  Vec2T<T> direction;  // unit direction of the ORCA line (permitted side on the left)
  Vec2T<T> u;          // smallest change of the relative velocity that leaves the velocity obstacle
};

// §4: for relative position p = p_b - p_a and relative velocity v = v_a - v_b, find u (the vector from
// v to the closest point on the boundary of VO^tau) and the outward normal n of that boundary.
// The ORCA line direction is n rotated clockwise, so that the side reached by v + u is on the left.
// `legs_tie` reports whether the leg choice was decided by an exact zero determinant, in which case
// the neighbour's line is not the exact mirror image and must be computed on its own.
template <class T>
HalfPlaneDelta<T> vo_delta(Vec2T<T> rel_pos, Vec2T<T> rel_vel, T combined_radius_m, T inv_tau, T inv_dt,
                           bool& legs_tie) {
  legs_tie = false;
  const T dist_sq = norm_sq(rel_pos);
  const T r_sq = combined_radius_m * combined_radius_m;
  HalfPlaneDelta<T> out;
  if (dist_sq > r_sq) {
    // Not colliding: VO^tau is the cone of the disc (p, r) cut off by the disc (p/tau, r/tau).
    const Vec2T<T> w = rel_vel - inv_tau * rel_pos;  // from the cut-off centre to v
    const T w_sq = norm_sq(w);
    const T w_dot_p = dot(w, rel_pos);
    // v projects onto the cut-off arc iff w points back towards the apex and lies inside the angle
    // the legs make (cos^2 between w and -p exceeds r^2/|p|^2); compared without division or sqrt.
    if (w_dot_p < T(0) && w_dot_p * w_dot_p > r_sq * w_sq) {
      const T w_len = std::sqrt(w_sq);
      const Vec2T<T> n = w / w_len;
      out.direction = {n.y, -n.x};
      out.u = (combined_radius_m * inv_tau - w_len) * n;
    } else {
      // Project on the nearer leg. The legs are the tangents from the origin to the disc (p, r);
      // leg_len = distance from the origin to the tangent point.
      const T leg_len = std::sqrt(dist_sq - r_sq);
      const T side = det(rel_pos, w);
      legs_tie = side == T(0);
      if (side > T(0)) {
        // Left leg: p rotated counter-clockwise by the half-angle, scaled to unit length.
        out.direction = Vec2T<T>{rel_pos.x * leg_len - rel_pos.y * combined_radius_m,
                                 rel_pos.x * combined_radius_m + rel_pos.y * leg_len} /
                        dist_sq;
      } else {
        // Right leg, pointing back towards the origin so the permitted side stays on the left.
        out.direction = -Vec2T<T>{rel_pos.x * leg_len + rel_pos.y * combined_radius_m,
                                  -rel_pos.x * combined_radius_m + rel_pos.y * leg_len} /
                        dist_sq;
      }
      out.u = dot(rel_vel, out.direction) * out.direction - rel_vel;
    }
  } else {
    // Already overlapping: resolve the overlap within one time step, i.e. leave the disc
    // (p/dt, r/dt) (the cut-off circle with tau replaced by dt).
    const Vec2T<T> w = rel_vel - inv_dt * rel_pos;
    const T w_sq = norm_sq(w);
    Vec2T<T> n;
    T w_len = T(0);
    if (w_sq > T(0)) {
      w_len = std::sqrt(w_sq);
      n = w / w_len;
    } else if (dist_sq > T(0)) {
      // v sits exactly at the centre: every direction is equally near; choose separating.
      n = -rel_pos / std::sqrt(dist_sq);
    } else {
      n = {T(1), T(0)};  // coincident centres: any fixed direction (the neighbour gets the opposite)
    }
    out.direction = {n.y, -n.x};
    out.u = (combined_radius_m * inv_dt - w_len) * n;
  }
  return out;
}

// §5.2, one dimension: best point on line k within the disc and within lines[0..k).
// In direction mode, `target` is a unit direction to go furthest along instead of a point to approach.
template <class T>
bool solve_on_line(const LineT<T>* lines, std::size_t k, T max_speed, Vec2T<T> target, bool direction_mode,
                   Vec2T<T>& result) {
  const LineT<T>& lk = lines[k];
  const T b = dot(lk.point, lk.direction);
  const T disc = b * b + max_speed * max_speed - norm_sq(lk.point);
  if (disc < T(0)) {
    return false;  // the line misses the max-speed disc
  }
  const T root = std::sqrt(disc);
  T t_lo = -b - root;
  T t_hi = -b + root;
  for (std::size_t i = 0; i < k; ++i) {
    const LineT<T>& li = lines[i];
    const T denom = det(lk.direction, li.direction);
    const T numer = det(li.direction, lk.point - li.point);
    if (std::fabs(denom) <= kParallelEps<T>) {
      if (numer < T(0)) {
        return false;  // parallel and line k lies entirely outside half-plane i
      }
      continue;
    }
    const T t = numer / denom;
    if (denom >= T(0)) {
      t_hi = std::min(t_hi, t);
    } else {
      t_lo = std::max(t_lo, t);
    }
    if (t_lo > t_hi) {
      return false;
    }
  }
  T t;
  if (direction_mode) {
    t = dot(target, lk.direction) > T(0) ? t_hi : t_lo;
  } else {
    t = std::clamp(dot(lk.direction, target - lk.point), t_lo, t_hi);
  }
  result = lk.point + t * lk.direction;
  return true;
}

// §5.2: incremental LP. Returns the index of the first line that made it infeasible, or `count`.
// On failure `result` holds the optimum of the lines before it.
template <class T>
std::size_t solve_2d(const LineT<T>* lines, std::size_t count, T max_speed, Vec2T<T> target, bool direction_mode,
                     Vec2T<T>& result) {
  if (direction_mode) {
    result = target * max_speed;
  } else {
    const T t_sq = norm_sq(target);
    result = t_sq > max_speed * max_speed ? (target / std::sqrt(t_sq)) * max_speed : target;
  }
  for (std::size_t i = 0; i < count; ++i) {
    // Only a violated constraint moves the optimum, and then onto its line.
    if (det(lines[i].direction, lines[i].point - result) > T(0)) {
      const Vec2T<T> kept = result;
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
template <class T>
void solve_3d(const LineT<T>* lines, std::size_t count, std::size_t first_fail, T max_speed, Vec2T<T>& result,
              std::vector<LineT<T>>& projected) {
  T worst = T(0);
  for (std::size_t i = first_fail; i < count; ++i) {
    const LineT<T>& li = lines[i];
    if (det(li.direction, li.point - result) <= worst) {
      continue;
    }
    projected.clear();
    for (std::size_t j = 0; j < i; ++j) {
      const LineT<T>& lj = lines[j];
      const T d = det(li.direction, lj.direction);
      LineT<T> pl;
      if (std::fabs(d) <= kParallelEps<T>) {
        if (dot(li.direction, lj.direction) > T(0)) {
          continue;  // same orientation: equal violation of i bounds j as well
        }
        pl.point = T(0.5) * (li.point + lj.point);  // opposite: the midline is the equal-violation set
      } else {
        pl.point = li.point + (det(lj.direction, li.point - lj.point) / d) * li.direction;
      }
      pl.direction = lj.direction - li.direction;
      pl.direction = pl.direction / norm(pl.direction);
      projected.push_back(pl);
    }
    const Vec2T<T> kept = result;
    // Go as far as possible into half-plane i (its inward normal), subject to the bisectors.
    if (solve_2d(projected.data(), projected.size(), max_speed, Vec2T<T>{-li.direction.y, li.direction.x}, true,
                 result) < projected.size()) {
      result = kept;  // can only fail by round-off; the previous point is the best known
    }
    worst = det(li.direction, li.point - result);
  }
}

}  // namespace

const char* to_string(Precision p) { return p == Precision::kFloat32 ? "float32" : "float64"; }

template <class T>
void ScratchT<T>::reserve(std::size_t n_agents) {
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

void Workspace::reserve(std::size_t n_agents, Precision precision) {
  if (precision == Precision::kFloat32) {
    f32.reserve(n_agents);
    agents_f32.reserve(n_agents);
    out_f32.reserve(n_agents);
  } else {
    f64.reserve(n_agents);
  }
}

template <class T>
LineT<T> orca_line(const AgentStateT<T>& a, const AgentStateT<T>& b, T inv_tau, T inv_dt) {
  bool tie = false;
  const HalfPlaneDelta<T> h =
      vo_delta(b.position - a.position, a.velocity - b.velocity, a.radius + b.radius, inv_tau, inv_dt, tie);
  // Reciprocity: each agent takes half of the change.
  return LineT<T>{a.velocity + T(0.5) * h.u, h.direction};
}

template <class T>
Vec2T<T> solve_lines(std::span<const LineT<T>> lines, T max_speed, Vec2T<T> pref, std::vector<LineT<T>>& scratch) {
  Vec2T<T> result;
  const std::size_t fail = solve_2d(lines.data(), lines.size(), max_speed, pref, false, result);
  if (fail < lines.size()) {
    solve_3d(lines.data(), lines.size(), fail, max_speed, result, scratch);
  }
  return result;
}

template <class T>
void compute_velocities_in(std::span<const AgentStateT<T>> agents, const Params& p,
                           std::span<Vec2T<T>> new_velocities, ScratchT<T>& ws) {
  assert(new_velocities.size() == agents.size());
  const std::size_t n = agents.size();
  ws.reserve(n);
  // The parameters are rounded to T first, then inverted in T (RVO2 keeps them as float).
  const T inv_tau = T(1) / static_cast<T>(p.time_horizon_s);
  const T inv_dt = T(1) / static_cast<T>(p.time_step_s);
  const T range = static_cast<T>(p.neighbor_dist_m);
  const T range_sq = range * range;
  const std::size_t max_nb =
      p.max_neighbors < 0 ? (n > 0 ? n - 1 : 0) : std::min<std::size_t>(static_cast<std::size_t>(p.max_neighbors), n > 0 ? n - 1 : 0);

  // Each pair's two half-planes are mirror images (u_ba = -u_ab, direction_ba = -direction_ab), so the
  // square roots of every pair are taken once. Negation is exact, so this holds in any precision.
  if (max_nb > 0) {
    for (std::size_t a = 0; a < n; ++a) {
      const AgentStateT<T>& sa = agents[a];
      for (std::size_t b = a + 1; b < n; ++b) {
        const AgentStateT<T>& sb = agents[b];
        const Vec2T<T> rel_pos = sb.position - sa.position;
        const T dist_sq = norm_sq(rel_pos);
        ws.pair_dist_sq[a * n + b] = dist_sq;
        ws.pair_dist_sq[b * n + a] = dist_sq;
        if (!(dist_sq < range_sq)) {
          continue;  // neither agent will consider the other
        }
        bool tie = false;
        const HalfPlaneDelta<T> h =
            vo_delta(rel_pos, sa.velocity - sb.velocity, sa.radius + sb.radius, inv_tau, inv_dt, tie);
        const Vec2T<T> half_u = T(0.5) * h.u;
        ws.pair_lines[a * n + b] = LineT<T>{sa.velocity + half_u, h.direction};
        if (!tie) {
          ws.pair_lines[b * n + a] = LineT<T>{sb.velocity - half_u, -h.direction};
        } else {
          ws.pair_lines[b * n + a] = orca_line(sb, sa, inv_tau, inv_dt);
        }
      }
    }
  }

  for (std::size_t a = 0; a < n; ++a) {
    const AgentStateT<T>& sa = agents[a];
    std::size_t count = 0;
    if (max_nb > 0) {
      // Keep the max_nb nearest within range, sorted by distance; later equals go after earlier ones.
      T limit_sq = range_sq;
      const T* dist_row = &ws.pair_dist_sq[a * n];
      for (std::size_t b = 0; b < n; ++b) {
        const T d = dist_row[b];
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
      const LineT<T>* row = &ws.pair_lines[a * n];
      for (std::size_t k = 0; k < count; ++k) {
        ws.lines[k] = row[ws.order[k]];
      }
    }
    new_velocities[a] = solve_lines(std::span<const LineT<T>>(ws.lines.data(), count), sa.max_speed,
                                    sa.pref_velocity, ws.projected);
  }
}

void compute_velocities(std::span<const AgentState> agents, const Params& p, std::span<Vec2> new_velocities,
                        Workspace& ws) {
  assert(new_velocities.size() == agents.size());
  if (p.precision == Precision::kFloat64) {
    compute_velocities_in<double>(agents, p, new_velocities, ws.f64);
    return;
  }
  const std::size_t n = agents.size();
  ws.agents_f32.resize(n);
  ws.out_f32.resize(n);
  const auto f = [](double v) { return static_cast<float>(v); };
  for (std::size_t i = 0; i < n; ++i) {
    const AgentState& s = agents[i];
    ws.agents_f32[i] = AgentStateT<float>{{f(s.position.x), f(s.position.y)},
                                          {f(s.velocity.x), f(s.velocity.y)},
                                          {f(s.pref_velocity.x), f(s.pref_velocity.y)},
                                          f(s.radius),
                                          f(s.max_speed)};
  }
  compute_velocities_in<float>(ws.agents_f32, p, ws.out_f32, ws.f32);
  for (std::size_t i = 0; i < n; ++i) {
    new_velocities[i] = {static_cast<double>(ws.out_f32[i].x), static_cast<double>(ws.out_f32[i].y)};
  }
}

template struct ScratchT<double>;
template struct ScratchT<float>;
template void compute_velocities_in<double>(std::span<const AgentStateT<double>>, const Params&,
                                            std::span<Vec2T<double>>, ScratchT<double>&);
template void compute_velocities_in<float>(std::span<const AgentStateT<float>>, const Params&,
                                           std::span<Vec2T<float>>, ScratchT<float>&);
template LineT<double> orca_line<double>(const AgentStateT<double>&, const AgentStateT<double>&, double, double);
template LineT<float> orca_line<float>(const AgentStateT<float>&, const AgentStateT<float>&, float, float);
template Vec2T<double> solve_lines<double>(std::span<const LineT<double>>, double, Vec2T<double>,
                                           std::vector<LineT<double>>&);
template Vec2T<float> solve_lines<float>(std::span<const LineT<float>>, float, Vec2T<float>,
                                         std::vector<LineT<float>>&);

}  // namespace casrl::orca
