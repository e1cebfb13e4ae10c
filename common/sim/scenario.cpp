#include "sim/scenario.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "core/error.h"
#include "sim/geometry.h"

namespace casrl::sim {

namespace {

constexpr double kPi = std::numbers::pi;

void face_goal(AgentSpec& a) { a.heading_rad = std::atan2(a.goal_y - a.start_y, a.goal_x - a.start_x); }

// Centre-distance clearance test against every earlier agent's start and goal.
bool clear_of_earlier(const std::vector<AgentSpec>& placed, const AgentSpec& c, double clearance) {
  for (const AgentSpec& o : placed) {
    const double need = c.radius_m + o.radius_m + clearance;
    if (norm2d(c.start_x - o.start_x, c.start_y - o.start_y) < need) return false;
    if (norm2d(c.goal_x - o.goal_x, c.goal_y - o.goal_y) < need) return false;
  }
  return true;
}

// Minimum of |p0 + v t| over t in [0, T].
double min_dist_linear(double px, double py, double vx, double vy, double T) {
  const double vv = vx * vx + vy * vy;
  double t = 0.0;
  if (vv > 0) t = std::clamp(-(px * vx + py * vy) / vv, 0.0, T);
  return norm2d(px + vx * t, py + vy * t);
}

// One placement of all n agents; false when an agent found no place in kMaxAttempts draws. The growth of `side`
// is cumulative, so a run that starts badly only gets worse (1.01^70,000 overflows to inf): past the limit the
// caller starts over with fresh draws instead of ending the run (about 1 scenario in 300,000 at 10 agents).
bool place_random(const ScenarioConfig& cfg, SplitMix64& rng, int n, std::vector<AgentSpec>& agents) {
  constexpr int kMaxAttempts = 100000;
  double side = n < 5 ? rng.uniform(4.0, 5.0) : rng.uniform(6.0, 8.0);
  for (int i = 0; i < n; ++i) {
    AgentSpec& c = agents[static_cast<std::size_t>(i)];
    const std::vector<AgentSpec> earlier(agents.begin(), agents.begin() + i);
    for (int attempt = 0;; ++attempt) {
      if (attempt > kMaxAttempts) return false;
      side *= 1.01;  // cumulative across agents, as in the reference
      c.start_x = rng.uniform(-side, side);
      c.start_y = rng.uniform(-side, side);
      c.goal_x = rng.uniform(-side, side);
      c.goal_y = rng.uniform(-side, side);
      if (!clear_of_earlier(earlier, c, cfg.clearance_m)) continue;
      if (i >= 1) {
        // Every agent after the first must potentially conflict with an earlier one.
        bool all_free = true;
        for (const AgentSpec& o : earlier) {
          if (!straight_lines_conflict_free(c, o, c.radius_m + o.radius_m + cfg.clearance_m)) {
            all_free = false;
            break;
          }
        }
        if (all_free) continue;
      }
      if (norm2d(c.start_x - c.goal_x, c.start_y - c.goal_y) > 0.5 * side) break;
    }
  }
  return true;
}

void generate_random(const ScenarioConfig& cfg, SplitMix64& rng, int n, std::vector<AgentSpec>& agents) {
  constexpr int kMaxRestarts = 100;
  for (int restart = 0; restart < kMaxRestarts; ++restart) {
    if (place_random(cfg, rng, n, agents)) return;
  }
  throw Error("random scenario: no placement of " + std::to_string(n) + " agents found in " +
              std::to_string(kMaxRestarts) + " fresh starts");
}

// Places agent `c` at angle-drawn positions on a circle until clear; grows the circle after 10 rejections.
void place_on_circle(const ScenarioConfig& cfg, SplitMix64& rng, const std::vector<AgentSpec>& earlier,
                     double& radius, double cx, double cy, AgentSpec& c) {
  int rejections = 0;
  while (true) {
    const double alpha = rng.uniform(0.0, 2.0 * kPi);
    c.start_x = cx + radius * std::cos(alpha);
    c.start_y = cy + radius * std::sin(alpha);
    c.goal_x = cx - radius * std::cos(alpha);
    c.goal_y = cy - radius * std::sin(alpha);
    if (clear_of_earlier(earlier, c, cfg.clearance_m)) return;
    if (++rejections > 10) radius *= 1.01;
    if (rejections > 100000) throw Error("circle scenario: no placement found");
  }
}

void generate_circle(const ScenarioConfig& cfg, SplitMix64& rng, int n, std::vector<AgentSpec>& agents) {
  double rc = n / 2.0 + rng.uniform(0.0, 2.0);
  for (int i = 0; i < n; ++i) {
    const std::vector<AgentSpec> earlier(agents.begin(), agents.begin() + i);
    place_on_circle(cfg, rng, earlier, rc, 0.0, 0.0, agents[static_cast<std::size_t>(i)]);
  }
}

void generate_swap(const ScenarioConfig& cfg, SplitMix64& rng, int n, std::vector<AgentSpec>& agents) {
  const double r_min = n / 2.0;
  const double r_swap = 1.5 + rng.uniform(0.0, 2.0);
  agents[0].start_x = -r_swap;
  agents[0].start_y = 0;
  agents[0].goal_x = r_swap;
  agents[0].goal_y = 0;
  agents[1].start_x = r_swap;
  agents[1].start_y = 0;
  agents[1].goal_x = -r_swap;
  agents[1].goal_y = 0;
  if (n <= 2) return;
  double rc = r_min + rng.uniform(0.0, 2.0);
  const double sign = rng.uniform() < 0.5 ? -1.0 : 1.0;
  const double cy = sign * (1.0 + r_min + rng.uniform(0.0, 2.0));
  for (int i = 2; i < n; ++i) {
    const std::vector<AgentSpec> earlier(agents.begin(), agents.begin() + i);
    place_on_circle(cfg, rng, earlier, rc, 0.0, cy, agents[static_cast<std::size_t>(i)]);
  }
}

}  // namespace

const char* to_string(ScenarioKind k) {
  switch (k) {
    case ScenarioKind::kRandom: return "random";
    case ScenarioKind::kCircle: return "circle";
    case ScenarioKind::kSwap: return "swap";
  }
  return "?";
}

const char* to_string(ScenarioFamily f) {
  switch (f) {
    case ScenarioFamily::kMixed: return "mixed";
    case ScenarioFamily::kRandom: return "random";
    case ScenarioFamily::kCircle: return "circle";
    case ScenarioFamily::kSwap: return "swap";
  }
  return "?";
}

const std::vector<std::string>& scenario_family_names() {
  static const std::vector<std::string> names = {
      to_string(ScenarioFamily::kMixed), to_string(ScenarioFamily::kRandom), to_string(ScenarioFamily::kCircle),
      to_string(ScenarioFamily::kSwap)};
  return names;
}

ScenarioFamily parse_family(const std::string& s) {
  const auto& names = scenario_family_names();
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (s == names[i]) return static_cast<ScenarioFamily>(i);
  }
  throw UsageError("unknown scenario family '" + s + "' (expected mixed, random, circle or swap)");
}

bool straight_lines_conflict_free(const AgentSpec& a, const AgentSpec& b, double clearance_m) {
  // Each agent moves at v_pref toward its goal and stops there; split time where the first one stops.
  auto motion = [](const AgentSpec& s, double& vx, double& vy, double& T) {
    const double d = norm2d(s.goal_x - s.start_x, s.goal_y - s.start_y);
    T = d / s.pref_speed_mps;
    vx = d > 0 ? (s.goal_x - s.start_x) / T : 0.0;
    vy = d > 0 ? (s.goal_y - s.start_y) / T : 0.0;
  };
  double avx, avy, aT, bvx, bvy, bT;
  motion(a, avx, avy, aT);
  motion(b, bvx, bvy, bT);
  const double t1 = std::min(aT, bT);
  // Phase 1: both move.
  double px = b.start_x - a.start_x;
  double py = b.start_y - a.start_y;
  if (min_dist_linear(px, py, bvx - avx, bvy - avy, t1) < clearance_m) return false;
  // Phase 2: only the slower-to-arrive one moves.
  px += (bvx - avx) * t1;
  py += (bvy - avy) * t1;
  const double t2 = std::max(aT, bT) - t1;
  const double rvx = aT > bT ? -avx : bvx;
  const double rvy = aT > bT ? -avy : bvy;
  return min_dist_linear(px, py, rvx, rvy, t2) >= clearance_m;
}

int draw_agent_count(const ScenarioConfig& cfg, SplitMix64& rng) {
  if (cfg.min_agents < 2 || cfg.max_agents < cfg.min_agents) {
    throw UsageError("scenario agent range must satisfy 2 <= min_agents <= max_agents");
  }
  // The spec's draw, kept bit for bit so that runs made before the option existed resume unchanged.
  if (cfg.agent_count_exponent == 0.0) return static_cast<int>(rng.uniform_int(cfg.min_agents, cfg.max_agents));
  double total = 0.0;
  for (int n = cfg.min_agents; n <= cfg.max_agents; ++n) total += std::pow(n, -cfg.agent_count_exponent);
  double u = rng.uniform() * total;
  for (int n = cfg.min_agents; n < cfg.max_agents; ++n) {
    u -= std::pow(n, -cfg.agent_count_exponent);
    if (u < 0.0) return n;
  }
  return cfg.max_agents;
}

Scenario generate_training_scenario(const ScenarioConfig& cfg, SplitMix64& rng) {
  Scenario sc;
  const int n = draw_agent_count(cfg, rng);
  sc.agents.resize(static_cast<std::size_t>(n));
  for (AgentSpec& a : sc.agents) {
    // Max of two draws: biased toward fast agents (density proportional to s - min).
    const double s1 = rng.uniform(cfg.min_speed_mps, cfg.max_speed_mps);
    const double s2 = rng.uniform(cfg.min_speed_mps, cfg.max_speed_mps);
    a.pref_speed_mps = std::max(s1, s2);
    a.radius_m = rng.uniform(cfg.min_radius_m, cfg.max_radius_m);
  }
  switch (cfg.family) {
    case ScenarioFamily::kMixed: {
      const double u = rng.uniform();
      sc.kind = u < cfg.p_swap ? ScenarioKind::kSwap
                               : (u < cfg.p_swap + cfg.p_circle ? ScenarioKind::kCircle : ScenarioKind::kRandom);
      break;
    }
    case ScenarioFamily::kRandom: sc.kind = ScenarioKind::kRandom; break;
    case ScenarioFamily::kCircle: sc.kind = ScenarioKind::kCircle; break;
    case ScenarioFamily::kSwap: sc.kind = ScenarioKind::kSwap; break;
  }
  switch (sc.kind) {
    case ScenarioKind::kRandom: generate_random(cfg, rng, n, sc.agents); break;
    case ScenarioKind::kCircle: generate_circle(cfg, rng, n, sc.agents); break;
    case ScenarioKind::kSwap: generate_swap(cfg, rng, n, sc.agents); break;
  }
  for (AgentSpec& a : sc.agents) {
    if (cfg.random_heading) {
      a.heading_rad = rng.uniform(-kPi, kPi);
    } else {
      face_goal(a);
    }
  }
  // Policy mix; at least one learning agent.
  sc.roles.resize(static_cast<std::size_t>(n));
  const double total = cfg.mix.noncooperative + cfg.mix.learning + cfg.mix.static_ + cfg.mix.greedy;
  bool any_learning = false;
  for (AgentRole& r : sc.roles) {
    const double u = rng.uniform() * total;
    const double to_learning = cfg.mix.noncooperative + cfg.mix.learning;
    r = u < cfg.mix.noncooperative ? AgentRole::kNonCooperative
        : u < to_learning          ? AgentRole::kLearning
        : u < to_learning + cfg.mix.static_ || cfg.mix.greedy <= 0 ? AgentRole::kStatic
                                                                    : AgentRole::kGreedy;
    any_learning = any_learning || r == AgentRole::kLearning;
  }
  if (!any_learning) sc.roles[static_cast<std::size_t>(rng.uniform_int(0, n - 1))] = AgentRole::kLearning;
  for (std::size_t i = 0; i < sc.agents.size(); ++i) sc.agents[i].learning = sc.roles[i] == AgentRole::kLearning;
  // Drawn last and only when asked for, so that the scenarios of runs without it stay bit for bit the same.
  if (cfg.greedy_learning_share > 0.0) sc.greedy_learning = rng.uniform() < cfg.greedy_learning_share;
  return sc;
}

std::vector<AgentSpec> demo_circle(int n, double circle_radius_m, double pref_speed_mps, double radius_m) {
  std::vector<AgentSpec> out(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double alpha = 2.0 * kPi * i / n;
    AgentSpec& a = out[static_cast<std::size_t>(i)];
    a.start_x = circle_radius_m * std::cos(alpha);
    a.start_y = circle_radius_m * std::sin(alpha);
    a.goal_x = -a.start_x;
    a.goal_y = -a.start_y;
    a.pref_speed_mps = pref_speed_mps;
    a.radius_m = radius_m;
    face_goal(a);
  }
  return out;
}

std::vector<AgentSpec> demo_pair_swaps(int pairs, double gap_m, double spacing_m, double pref_speed_mps,
                                       double radius_m) {
  std::vector<AgentSpec> out;
  for (int p = 0; p < pairs; ++p) {
    const double y = (p - (pairs - 1) / 2.0) * spacing_m;
    for (int side = 0; side < 2; ++side) {
      AgentSpec a;
      a.start_x = side == 0 ? -gap_m / 2 : gap_m / 2;
      a.start_y = y;
      a.goal_x = -a.start_x;
      a.goal_y = y;
      a.pref_speed_mps = pref_speed_mps;
      a.radius_m = radius_m;
      face_goal(a);
      out.push_back(a);
    }
  }
  return out;
}

}  // namespace casrl::sim
