// ORCA velocity solver (van den Berg, Guy, Lin, Manocha, "Reciprocal n-body collision avoidance", 2011).
// Agents only (no static obstacles), no heap allocation per call after warm-up.
// The neighbour order and the LP rules follow the reference implementation RVO2 so that results agree
// with it to round-off (spec 1.8, 1.10; shared/fixtures/ORCA_FIXTURES.md).
//
// The core is a template on the scalar type, instantiated for double and float in orca.cpp. RVO2 computes
// in float32; the float instantiation performs the same operations in the same order in float, and lands
// on RVO2's result bit for bit (all 1,791 fixture agents), where double only agrees to ~1e-7.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace casrl::orca {

template <class T>
struct Vec2T {
  T x = T(0);
  T y = T(0);

  constexpr Vec2T operator+(Vec2T o) const { return {x + o.x, y + o.y}; }
  constexpr Vec2T operator-(Vec2T o) const { return {x - o.x, y - o.y}; }
  constexpr Vec2T operator-() const { return {-x, -y}; }
  constexpr Vec2T operator*(T s) const { return {x * s, y * s}; }
  // One reciprocal, two products: the usual vector-by-scalar division. In float it reproduces all RVO2
  // fixture results; two true divisions round differently (about half the agents then miss by an ulp or more).
  constexpr Vec2T operator/(T s) const {
    const T inv = T(1) / s;
    return {x * inv, y * inv};
  }
  constexpr Vec2T& operator+=(Vec2T o) { x += o.x; y += o.y; return *this; }
  constexpr Vec2T& operator-=(Vec2T o) { x -= o.x; y -= o.y; return *this; }
  constexpr bool operator==(const Vec2T&) const = default;
};

template <class T>
constexpr Vec2T<T> operator*(T s, Vec2T<T> v) { return {s * v.x, s * v.y}; }
template <class T>
constexpr T dot(Vec2T<T> a, Vec2T<T> b) { return a.x * b.x + a.y * b.y; }
// z component of the 3-D cross product; > 0 when b is counter-clockwise from a.
template <class T>
constexpr T det(Vec2T<T> a, Vec2T<T> b) { return a.x * b.y - a.y * b.x; }
template <class T>
constexpr T norm_sq(Vec2T<T> v) { return dot(v, v); }
template <class T>
inline T norm(Vec2T<T> v) { return std::sqrt(norm_sq(v)); }

template <class T>
struct AgentStateT {
  Vec2T<T> position;       // m
  Vec2T<T> velocity;       // current velocity, m/s
  Vec2T<T> pref_velocity;  // preferred velocity, m/s
  T radius = T(0);         // m (the ORCA radius; casrl passes 1.05 x the true radius)
  T max_speed = T(0);      // m/s
};

// Directed line: the permitted half-plane is to the left of `direction` (unit) through `point`.
template <class T>
struct LineT {
  Vec2T<T> point;
  Vec2T<T> direction;
};

using Vec2 = Vec2T<double>;
using AgentState = AgentStateT<double>;
using Line = LineT<double>;

// Arithmetic of the solver behind the double API. kFloat32 rounds every input to float and computes in
// float like RVO2 (the inputs casrl passes are float32 values already, so nothing is lost).
enum class Precision { kFloat64, kFloat32 };
const char* to_string(Precision p);

struct Params {
  double time_horizon_s = 5.0;
  double time_step_s = 0.2;  // only used by the "already colliding" branch (1/dt instead of 1/tau)
  int max_neighbors = -1;    // < 0: all agents
  double neighbor_dist_m = std::numeric_limits<double>::infinity();
  Precision precision = Precision::kFloat64;  // used by the double API only
};

// Scratch memory of the core in arithmetic T, reused between calls. Grows to the largest scene seen.
template <class T>
struct ScratchT {
  std::vector<LineT<T>> pair_lines;    // [i * n + j]: ORCA line of agent i induced by agent j
  std::vector<T> pair_dist_sq;         // [i * n + j]: squared centre distance
  std::vector<std::uint32_t> order;    // neighbour indices of the current agent, nearest first
  std::vector<T> order_dist_sq;        // matching squared distances
  std::vector<LineT<T>> lines;         // ORCA lines of the current agent, in neighbour order
  std::vector<LineT<T>> projected;     // 3-D fallback: constraints projected onto one failed line
  std::size_t capacity_agents = 0;

  void reserve(std::size_t n_agents);
};

// Scratch memory of the double API, for either precision. Never shrinks.
struct Workspace {
  ScratchT<double> f64;
  ScratchT<float> f32;
  std::vector<AgentStateT<float>> agents_f32;  // float copies of the inputs (Precision::kFloat32)
  std::vector<Vec2T<float>> out_f32;

  void reserve(std::size_t n_agents, Precision precision = Precision::kFloat64);
};

// Computes every agent's new velocity from the same old state (positions are not changed), in the
// arithmetic p.precision selects. new_velocities.size() must equal agents.size().
void compute_velocities(std::span<const AgentState> agents, const Params& p, std::span<Vec2> new_velocities,
                        Workspace& ws);

// The core in arithmetic T (float or double); p.precision is ignored, the parameters are rounded to T.
template <class T>
void compute_velocities_in(std::span<const AgentStateT<T>> agents, const Params& p,
                           std::span<Vec2T<T>> new_velocities, ScratchT<T>& ws);

// Building blocks, exposed for tests.

// ORCA half-plane of an agent (position/velocity/radius a) induced by a neighbour b, taking half of the
// avoidance effort. inv_tau = 1/time horizon, inv_dt = 1/time step.
template <class T>
LineT<T> orca_line(const AgentStateT<T>& a, const AgentStateT<T>& b, T inv_tau, T inv_dt);

// Velocity closest to `pref` inside the disc |v| <= max_speed that satisfies every line; when the
// half-planes have no common point inside the disc, the velocity minimising the largest violation.
template <class T>
Vec2T<T> solve_lines(std::span<const LineT<T>> lines, T max_speed, Vec2T<T> pref, std::vector<LineT<T>>& scratch);

extern template struct ScratchT<double>;
extern template struct ScratchT<float>;
extern template void compute_velocities_in<double>(std::span<const AgentStateT<double>>, const Params&,
                                                   std::span<Vec2T<double>>, ScratchT<double>&);
extern template void compute_velocities_in<float>(std::span<const AgentStateT<float>>, const Params&,
                                                  std::span<Vec2T<float>>, ScratchT<float>&);
extern template LineT<double> orca_line<double>(const AgentStateT<double>&, const AgentStateT<double>&, double,
                                                double);
extern template LineT<float> orca_line<float>(const AgentStateT<float>&, const AgentStateT<float>&, float, float);
extern template Vec2T<double> solve_lines<double>(std::span<const LineT<double>>, double, Vec2T<double>,
                                                  std::vector<LineT<double>>&);
extern template Vec2T<float> solve_lines<float>(std::span<const LineT<float>>, float, Vec2T<float>,
                                                std::vector<LineT<float>>&);

}  // namespace casrl::orca
