// ORCA velocity solver (van den Berg, Guy, Lin, Manocha, "Reciprocal n-body collision avoidance", 2011).
// Agents only (no static obstacles), double precision, no heap allocation per call after warm-up.
// The neighbour order and the LP rules follow the reference implementation RVO2 so that results agree
// with it to round-off (spec 1.8, 1.10; shared/fixtures/ORCA_FIXTURES.md).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace casrl::orca {

struct Vec2 {
  double x = 0.0;
  double y = 0.0;

  constexpr Vec2 operator+(Vec2 o) const { return {x + o.x, y + o.y}; }
  constexpr Vec2 operator-(Vec2 o) const { return {x - o.x, y - o.y}; }
  constexpr Vec2 operator-() const { return {-x, -y}; }
  constexpr Vec2 operator*(double s) const { return {x * s, y * s}; }
  constexpr Vec2 operator/(double s) const { return {x / s, y / s}; }
  constexpr Vec2& operator+=(Vec2 o) { x += o.x; y += o.y; return *this; }
  constexpr Vec2& operator-=(Vec2 o) { x -= o.x; y -= o.y; return *this; }
  constexpr bool operator==(const Vec2&) const = default;
};

constexpr Vec2 operator*(double s, Vec2 v) { return {s * v.x, s * v.y}; }
constexpr double dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }
// z component of the 3-D cross product; > 0 when b is counter-clockwise from a.
constexpr double det(Vec2 a, Vec2 b) { return a.x * b.y - a.y * b.x; }
constexpr double norm_sq(Vec2 v) { return dot(v, v); }
inline double norm(Vec2 v) { return std::sqrt(norm_sq(v)); }

struct AgentState {
  Vec2 position;       // m
  Vec2 velocity;       // current velocity, m/s
  Vec2 pref_velocity;  // preferred velocity, m/s
  double radius = 0.0;     // m (the ORCA radius; casrl passes 1.05 x the true radius)
  double max_speed = 0.0;  // m/s
};

struct Params {
  double time_horizon_s = 5.0;
  double time_step_s = 0.2;  // only used by the "already colliding" branch (1/dt instead of 1/tau)
  int max_neighbors = -1;    // < 0: all agents
  double neighbor_dist_m = std::numeric_limits<double>::infinity();
};

// Directed line: the permitted half-plane is to the left of `direction` (unit) through `point`.
struct Line {
  Vec2 point;
  Vec2 direction;
};

// Scratch memory reused between calls. Grows to the largest scene seen, never shrinks.
struct Workspace {
  std::vector<Line> pair_lines;       // [i * n + j]: ORCA line of agent i induced by agent j
  std::vector<double> pair_dist_sq;   // [i * n + j]: squared centre distance
  std::vector<std::uint32_t> order;   // neighbour indices of the current agent, nearest first
  std::vector<double> order_dist_sq;  // matching squared distances
  std::vector<Line> lines;            // ORCA lines of the current agent, in neighbour order
  std::vector<Line> projected;        // 3-D fallback: constraints projected onto one failed line
  std::size_t capacity_agents = 0;

  void reserve(std::size_t n_agents);
};

// Computes every agent's new velocity from the same old state (positions are not changed).
// new_velocities.size() must equal agents.size().
void compute_velocities(std::span<const AgentState> agents, const Params& p,
                        std::span<Vec2> new_velocities, Workspace& ws);

// Building blocks, exposed for tests.

// ORCA half-plane of an agent (position/velocity/radius a) induced by a neighbour b, taking half of the
// avoidance effort. inv_tau = 1/time horizon, inv_dt = 1/time step.
Line orca_line(const AgentState& a, const AgentState& b, double inv_tau, double inv_dt);

// Velocity closest to `pref` inside the disc |v| <= max_speed that satisfies every line; when the
// half-planes have no common point inside the disc, the velocity minimising the largest violation.
Vec2 solve_lines(std::span<const Line> lines, double max_speed, Vec2 pref, std::vector<Line>& scratch);

}  // namespace casrl::orca
