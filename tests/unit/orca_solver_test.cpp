// ORCA solver: agreement with RVO2's doStep on the golden fixture (shared/fixtures/ORCA_FIXTURES.md) and
// hand-made properties.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "orca/orca.h"

namespace {

using casrl::orca::AgentState;
using casrl::orca::Line;
using casrl::orca::Params;
using casrl::orca::Vec2;
using casrl::orca::Workspace;

struct Scene {
  std::vector<AgentState> agents;
  std::vector<Vec2> expected;
  double time_horizon_s = 0.0;
  double time_step_s = 0.0;
};

// One Scene per `config`, in file order; radius = rvo_radius, max speed = pref_speed.
std::vector<Scene> load_fixture() {
  const std::string path = std::string(CASRL_SHARED_DIR) + "/fixtures/orca_single_step.csv";
  std::ifstream in(path);
  REQUIRE(in.good());
  std::string line;
  std::getline(in, line);  // header
  REQUIRE(line.rfind("config,agent,px,py,vx,vy,radius,rvo_radius,pref_speed,pref_vx,pref_vy,", 0) == 0);
  std::vector<Scene> scenes;
  long last_config = -1;
  while (std::getline(in, line)) {
    if (line.empty()) {
      continue;
    }
    std::vector<double> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) {
      f.push_back(std::stod(cell));
    }
    REQUIRE(f.size() == 15);
    const long config = static_cast<long>(f[0]);
    if (config != last_config) {
      scenes.emplace_back();
      last_config = config;
    }
    Scene& s = scenes.back();
    AgentState a;
    a.position = {f[2], f[3]};
    a.velocity = {f[4], f[5]};
    a.radius = f[7];
    a.max_speed = f[8];
    a.pref_velocity = {f[9], f[10]};
    s.agents.push_back(a);
    s.expected.push_back({f[13], f[14]});
    s.time_horizon_s = f[11];
    // RVO2 works in float32 and received float32(0.2) = 0.20000000298023224 (ORCA_FIXTURES.md).
    s.time_step_s = static_cast<double>(static_cast<float>(f[12]));
  }
  return scenes;
}

Params params_for(const Scene& s) {
  Params p;
  p.time_horizon_s = s.time_horizon_s;
  p.time_step_s = s.time_step_s;
  return p;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const auto idx = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(idx, v.size() - 1)];
}

// Largest violation of the agent's ORCA half-planes (positive = outside).
double max_violation(std::span<const AgentState> agents, std::size_t i, const Params& p, Vec2 v) {
  double worst = -1e300;
  for (std::size_t j = 0; j < agents.size(); ++j) {
    if (j == i) continue;
    const Line l = casrl::orca::orca_line(agents[i], agents[j], 1.0 / p.time_horizon_s, 1.0 / p.time_step_s);
    worst = std::max(worst, casrl::orca::det(l.direction, l.point - v));
  }
  return worst;
}

struct FixtureAgreement {
  std::vector<double> errors;  // |new_v - RVO2's new_v| per agent, m/s
  std::size_t exact = 0;       // agents whose both components equal RVO2's bit for bit
  std::size_t above_1e4 = 0;
  double worst = 0.0;
  std::size_t worst_config = 0, worst_agent = 0;
};

FixtureAgreement run_fixture(const std::vector<Scene>& scenes, casrl::orca::Precision precision) {
  Workspace ws;
  std::vector<Vec2> out;
  FixtureAgreement r;
  for (std::size_t c = 0; c < scenes.size(); ++c) {
    const Scene& s = scenes[c];
    out.assign(s.agents.size(), Vec2{});
    Params p = params_for(s);
    p.precision = precision;
    casrl::orca::compute_velocities(s.agents, p, out, ws);
    for (std::size_t i = 0; i < s.agents.size(); ++i) {
      const double e = casrl::orca::norm(out[i] - s.expected[i]);
      r.errors.push_back(e);
      if (out[i] == s.expected[i]) ++r.exact;
      if (e > 1e-4) {
        ++r.above_1e4;
        std::printf("orca fixture (%s): config %zu agent %zu |dv| = %.3g\n", casrl::orca::to_string(precision), c, i,
                    e);
      }
      if (e > r.worst) {
        r.worst = e;
        r.worst_config = c;
        r.worst_agent = i;
      }
    }
  }
  std::printf("orca fixture (%s) |dv| m/s over %zu agents: median %.3g p90 %.3g p99 %.3g p99.9 %.3g max %.3g "
              "(config %zu agent %zu); %zu above 1e-4; %zu bit-exact\n",
              casrl::orca::to_string(precision), r.errors.size(), quantile(r.errors, 0.5), quantile(r.errors, 0.9),
              quantile(r.errors, 0.99), quantile(r.errors, 0.999), r.worst, r.worst_config, r.worst_agent,
              r.above_1e4, r.exact);
  return r;
}

}  // namespace

TEST_CASE("orca: matches RVO2 doStep on the golden fixture (double)", "[orca]") {
  const std::vector<Scene> scenes = load_fixture();
  REQUIRE(scenes.size() == 300);
  const FixtureAgreement r = run_fixture(scenes, casrl::orca::Precision::kFloat64);
  REQUIRE(r.errors.size() == 1791);
  // Round-off band of a double implementation (ORCA_FIXTURES.md, "Suggested tolerances").
  CHECK(r.worst <= 2e-3);
  CHECK(r.above_1e4 <= 5);
}

TEST_CASE("orca: float32 mode reproduces RVO2 doStep on the golden fixture", "[orca]") {
  const std::vector<Scene> scenes = load_fixture();
  REQUIRE(scenes.size() == 300);
  const FixtureAgreement r = run_fixture(scenes, casrl::orca::Precision::kFloat32);
  REQUIRE(r.errors.size() == 1791);
  // Same operations in the same order in float32 as RVO2: every agent is expected bit for bit (a single
  // rounding difference would show up here first; it would still be within the double band below).
  CHECK(r.exact == r.errors.size());
  CHECK(r.worst <= 2e-3);
  CHECK(r.above_1e4 <= 5);
}

TEST_CASE("orca: fixture results respect max speed and feasible half-planes", "[orca]") {
  const std::vector<Scene> scenes = load_fixture();
  Workspace ws;
  std::vector<Vec2> out;
  std::size_t infeasible = 0;
  for (const Scene& s : scenes) {
    out.assign(s.agents.size(), Vec2{});
    const Params p = params_for(s);
    casrl::orca::compute_velocities(s.agents, p, out, ws);
    for (std::size_t i = 0; i < s.agents.size(); ++i) {
      CHECK(casrl::orca::norm(out[i]) <= s.agents[i].max_speed + 1e-9);
      // The reference marks an agent infeasible when its result violates a half-plane by > 1e-5.
      if (max_violation(s.agents, i, p, out[i]) > 1e-5) ++infeasible;
    }
  }
  std::printf("orca fixture: %zu agents from the 3-D fallback (reference: 390)\n", infeasible);
  CHECK(infeasible >= 380);
  CHECK(infeasible <= 400);
}

TEST_CASE("orca: a lone agent gets its preferred velocity, clamped to max speed", "[orca]") {
  Workspace ws;
  Params p;
  std::vector<Vec2> out(1);
  AgentState a{{1.0, 2.0}, {0.3, -0.1}, {0.6, 0.8}, 0.5, 1.5};
  casrl::orca::compute_velocities(std::span<const AgentState>(&a, 1), p, out, ws);
  CHECK(out[0] == a.pref_velocity);

  a.pref_velocity = {3.0, 4.0};  // |pref| = 5 > 1.5
  casrl::orca::compute_velocities(std::span<const AgentState>(&a, 1), p, out, ws);
  CHECK(out[0].x == Approx(0.9).margin(1e-12));
  CHECK(out[0].y == Approx(1.2).margin(1e-12));

  // A far neighbour outside neighbor_dist_m, or max_neighbors = 0, is ignored as well.
  std::vector<AgentState> two{a, AgentState{{1.0, 4.0}, {0.0, 0.0}, {0.0, 0.0}, 0.5, 1.0}};
  two[0].pref_velocity = {0.0, 1.0};
  out.resize(2);
  p.neighbor_dist_m = 1.0;
  casrl::orca::compute_velocities(two, p, out, ws);
  CHECK(out[0] == two[0].pref_velocity);
  p.neighbor_dist_m = std::numeric_limits<double>::infinity();
  p.max_neighbors = 0;
  casrl::orca::compute_velocities(two, p, out, ws);
  CHECK(out[0] == two[0].pref_velocity);
  p.max_neighbors = -1;
  casrl::orca::compute_velocities(two, p, out, ws);
  CHECK(out[0].y < 1.0);  // now it yields to the agent in front
}

TEST_CASE("orca: head-on pair deflects symmetrically and satisfies its half-planes", "[orca]") {
  Workspace ws;
  Params p;
  std::vector<AgentState> agents{
      AgentState{{-2.0, 0.01}, {1.0, 0.0}, {1.0, 0.0}, 0.5, 1.0},
      AgentState{{2.0, -0.01}, {-1.0, 0.0}, {-1.0, 0.0}, 0.5, 1.0},
  };
  std::vector<Vec2> out(2);
  casrl::orca::compute_velocities(agents, p, out, ws);
  INFO("v0 = (" << out[0].x << ", " << out[0].y << "), v1 = (" << out[1].x << ", " << out[1].y << ")");
  // Point symmetry of the set-up gives v1 = -v0.
  CHECK(out[1].x == Approx(-out[0].x).margin(1e-12));
  CHECK(out[1].y == Approx(-out[0].y).margin(1e-12));
  CHECK(std::fabs(out[0].y) > 1e-3);  // it deflects sideways
  CHECK(out[0].y * out[1].y < 0.0);   // in opposite directions (both pass on the same side)
  for (std::size_t i = 0; i < 2; ++i) {
    CHECK(max_violation(agents, i, p, out[i]) <= 1e-9);
    CHECK(casrl::orca::norm(out[i]) <= agents[i].max_speed + 1e-9);
  }
}

TEST_CASE("orca: overlapping pair uses the one-step branch and separates", "[orca]") {
  Workspace ws;
  Params p;
  std::vector<AgentState> agents{
      AgentState{{0.0, 0.0}, {0.0, 0.0}, {1.0, 0.0}, 0.5, 1.0},
      AgentState{{0.9, 0.0}, {0.0, 0.0}, {-1.0, 0.0}, 0.5, 1.0},
  };
  std::vector<Vec2> out(2);
  casrl::orca::compute_velocities(agents, p, out, ws);
  // Overlap 0.1 m resolved within one step: relative speed >= 0.1 / dt, half each, moving apart.
  CHECK(out[0].x <= -0.5 * 0.1 / p.time_step_s + 1e-9);
  CHECK(out[1].x >= 0.5 * 0.1 / p.time_step_s - 1e-9);
}

TEST_CASE("orca: random crowds never exceed max speed, workspace does not reallocate", "[orca]") {
  // When two constraints are nearly parallel (|det| just above 1e-5) the 3-D fallback intersects the
  // max-speed circle with a line whose point is ~1e4 m away; b^2 + r^2 - |p|^2 then loses about
  // eps*|p|^2. In double |v| overshoots by ~1e-8 at worst. In float (as in RVO2 itself) a few agents of
  // these heavily overlapping random crowds overshoot by up to ~0.3 m/s, so there only the share of
  // such agents and a gross bound are checked.
  const auto precision = GENERATE(casrl::orca::Precision::kFloat64, casrl::orca::Precision::kFloat32);
  const bool f64 = precision == casrl::orca::Precision::kFloat64;
  const double tol = f64 ? 1e-6 : 1e-4;
  std::size_t over_tol = 0, total = 0;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Workspace ws;
  Params p;
  p.precision = precision;
  std::vector<AgentState> agents;
  std::vector<Vec2> out;
  ws.reserve(12, precision);
  const void* lines_before = f64
                                 ? static_cast<const void*>(ws.f64.pair_lines.data())
                                 : static_cast<const void*>(ws.f32.pair_lines.data());
  double worst_excess = -1.0;
  for (int scene = 0; scene < 2000; ++scene) {
    const std::size_t n = 2 + static_cast<std::size_t>(scene % 11);
    agents.resize(n);
    for (AgentState& a : agents) {
      a.position = {2.0 * u(rng), 2.0 * u(rng)};
      a.max_speed = 0.5 + 0.75 * (u(rng) + 1.0);
      a.velocity = {u(rng) * a.max_speed * 0.7, u(rng) * a.max_speed * 0.7};
      a.pref_velocity = {u(rng) * 2.0, u(rng) * 2.0};
      a.radius = 0.2 + 0.3 * (u(rng) + 1.0);
    }
    p.max_neighbors = scene % 3 == 0 ? 3 : -1;
    out.assign(n, Vec2{});
    casrl::orca::compute_velocities(agents, p, out, ws);
    for (std::size_t i = 0; i < n; ++i) {
      REQUIRE(std::isfinite(out[i].x));
      REQUIRE(std::isfinite(out[i].y));
      // Compare with max speed as the solver saw it (float mode rounds it to float).
      const double max_speed =
          f64 ? agents[i].max_speed : static_cast<double>(static_cast<float>(agents[i].max_speed));
      const double excess = casrl::orca::norm(out[i]) - max_speed;
      worst_excess = std::max(worst_excess, excess);
      ++total;
      if (excess > tol) ++over_tol;
      CHECK(excess <= (f64 ? tol : 0.5 * max_speed));
    }
  }
  std::printf("orca random crowds (%s): largest |v| - max_speed %.3g; %zu of %zu agents above %.0e\n",
              casrl::orca::to_string(precision), worst_excess, over_tol, total, tol);
  CHECK(over_tol * 100 <= total);  // f64: none expected; f32: under 1 %
  const void* lines_after = f64
                                ? static_cast<const void*>(ws.f64.pair_lines.data())
                                : static_cast<const void*>(ws.f32.pair_lines.data());
  CHECK(lines_after == lines_before);
}
