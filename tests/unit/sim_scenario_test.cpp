// Training scenario generators (spec §1.9, D9) and demo formations: invariants and reproducibility.
#include <catch2/catch.hpp>

#include <cmath>
#include <map>

#include "core/error.h"
#include "core/rng.h"
#include "sim/geometry.h"
#include "sim/scenario.h"

namespace sim = casrl::sim;

namespace {

void check_clearance(const sim::Scenario& sc, double clearance) {
  for (std::size_t i = 0; i < sc.agents.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      const auto& a = sc.agents[i];
      const auto& b = sc.agents[j];
      const double need = a.radius_m + b.radius_m + clearance;
      REQUIRE(sim::norm2d(a.start_x - b.start_x, a.start_y - b.start_y) >= need - 1e-12);
      REQUIRE(sim::norm2d(a.goal_x - b.goal_x, a.goal_y - b.goal_y) >= need - 1e-12);
    }
  }
}

}  // namespace

TEST_CASE("training scenarios respect counts, ranges, clearance and the policy mix", "[scenario]") {
  sim::ScenarioConfig cfg;
  cfg.max_agents = 10;
  auto rng = casrl::make_stream(1, {0, 0});
  std::map<sim::ScenarioKind, int> kinds;
  std::map<int, int> counts;
  int learning = 0, total = 0;
  for (int e = 0; e < 600; ++e) {
    const sim::Scenario sc = sim::generate_training_scenario(cfg, rng);
    const int n = static_cast<int>(sc.agents.size());
    REQUIRE(n >= 2);
    REQUIRE(n <= 10);
    ++counts[n];
    ++kinds[sc.kind];
    bool any_learning = false;
    for (std::size_t i = 0; i < sc.agents.size(); ++i) {
      const auto& a = sc.agents[i];
      REQUIRE(a.pref_speed_mps >= 0.5);
      REQUIRE(a.pref_speed_mps <= 2.0);
      REQUIRE(a.radius_m >= 0.2);
      REQUIRE(a.radius_m <= 0.8);
      REQUIRE(a.heading_rad >= -M_PI);
      REQUIRE(a.heading_rad <= M_PI);
      REQUIRE(a.learning == (sc.roles[i] == sim::AgentRole::kLearning));
      any_learning = any_learning || a.learning;
      learning += a.learning ? 1 : 0;
      ++total;
    }
    REQUIRE(any_learning);
    check_clearance(sc, cfg.clearance_m);
  }
  // Every agent count occurs; the kinds follow 70 / 15 / 15.
  CHECK(counts.size() == 9);
  CHECK(kinds[sim::ScenarioKind::kRandom] > 360);
  CHECK(kinds[sim::ScenarioKind::kSwap] > 50);
  CHECK(kinds[sim::ScenarioKind::kCircle] > 50);
  CHECK(static_cast<double>(learning) / total > 0.85);
}

TEST_CASE("v_pref is the max of two draws (biased toward fast agents)", "[scenario]") {
  sim::ScenarioConfig cfg;
  auto rng = casrl::make_stream(2, {});
  double sum = 0;
  int n = 0;
  for (int e = 0; e < 400; ++e) {
    for (const auto& a : sim::generate_training_scenario(cfg, rng).agents) {
      sum += a.pref_speed_mps;
      ++n;
    }
  }
  // E[max of two U(0.5, 2)] = 0.5 + 1.5 * 2/3 = 1.5 (a single draw would give 1.25).
  CHECK(sum / n == Approx(1.5).margin(0.03));
}

TEST_CASE("random scenarios: every agent after the first conflicts with an earlier one", "[scenario]") {
  sim::ScenarioConfig cfg;
  cfg.family = sim::ScenarioFamily::kRandom;
  auto rng = casrl::make_stream(3, {});
  for (int e = 0; e < 100; ++e) {
    const sim::Scenario sc = sim::generate_training_scenario(cfg, rng);
    REQUIRE(sc.kind == sim::ScenarioKind::kRandom);
    for (std::size_t i = 1; i < sc.agents.size(); ++i) {
      bool conflicts = false;
      for (std::size_t j = 0; j < i; ++j) {
        const double c = sc.agents[i].radius_m + sc.agents[j].radius_m + cfg.clearance_m;
        conflicts = conflicts || !sim::straight_lines_conflict_free(sc.agents[i], sc.agents[j], c);
      }
      REQUIRE(conflicts);
    }
  }
}

TEST_CASE("circle and swap goals are antipodal", "[scenario]") {
  auto rng = casrl::make_stream(4, {});
  sim::ScenarioConfig cfg;
  cfg.family = sim::ScenarioFamily::kCircle;
  for (int e = 0; e < 50; ++e) {
    for (const auto& a : sim::generate_training_scenario(cfg, rng).agents) {
      CHECK(a.goal_x == Approx(-a.start_x));
      CHECK(a.goal_y == Approx(-a.start_y));
    }
  }
  cfg.family = sim::ScenarioFamily::kSwap;
  for (int e = 0; e < 50; ++e) {
    const auto sc = sim::generate_training_scenario(cfg, rng);
    CHECK(sc.agents[0].start_y == 0.0);
    CHECK(sc.agents[0].goal_x == -sc.agents[0].start_x);
    CHECK(sc.agents[1].start_x == -sc.agents[0].start_x);
  }
}

TEST_CASE("the same stream gives the same scenario, another stream a different one", "[scenario]") {
  sim::ScenarioConfig cfg;
  auto a = casrl::make_stream(7, {1, 5});
  auto b = casrl::make_stream(7, {1, 5});
  auto c = casrl::make_stream(7, {2, 5});
  const auto sa = sim::generate_training_scenario(cfg, a);
  const auto sb = sim::generate_training_scenario(cfg, b);
  const auto sc = sim::generate_training_scenario(cfg, c);
  REQUIRE(sa.agents.size() == sb.agents.size());
  for (std::size_t i = 0; i < sa.agents.size(); ++i) {
    CHECK(sa.agents[i].start_x == sb.agents[i].start_x);
    CHECK(sa.agents[i].heading_rad == sb.agents[i].heading_rad);
  }
  CHECK(sa.agents[0].start_x != sc.agents[0].start_x);
}

TEST_CASE("straight-line conflict test", "[scenario]") {
  sim::AgentSpec a, b;
  a.start_x = -5;
  a.goal_x = 5;
  b.start_x = 5;
  b.goal_x = -5;
  CHECK_FALSE(sim::straight_lines_conflict_free(a, b, 1.0));  // head-on
  b.start_y = b.goal_y = 3;
  CHECK(sim::straight_lines_conflict_free(a, b, 1.0));  // parallel lanes 3 m apart
}

TEST_CASE("bad agent range and unknown family are rejected", "[scenario]") {
  sim::ScenarioConfig cfg;
  cfg.min_agents = 5;
  cfg.max_agents = 3;
  auto rng = casrl::make_stream(1, {});
  CHECK_THROWS_AS(sim::generate_training_scenario(cfg, rng), casrl::UsageError);
  CHECK_THROWS_AS(sim::parse_family("spiral"), casrl::UsageError);
  CHECK(sim::parse_family("swap") == sim::ScenarioFamily::kSwap);
}

TEST_CASE("demo formations", "[scenario]") {
  const auto c = sim::demo_circle(16, 8.0);
  REQUIRE(c.size() == 16);
  for (const auto& a : c) {
    CHECK(sim::norm2d(a.start_x, a.start_y) == Approx(8.0));
    CHECK(a.goal_x == Approx(-a.start_x));
    CHECK(a.heading_rad == Approx(std::atan2(a.goal_y - a.start_y, a.goal_x - a.start_x)));
  }
  const auto p = sim::demo_pair_swaps(3);
  REQUIRE(p.size() == 6);
  CHECK(p[0].goal_x == p[1].start_x);
  CHECK(p[0].start_y == p[1].start_y);
}

TEST_CASE("a random scenario whose first placement runs away starts over instead of failing the run", "[scenario]") {
  // Stream 24678 draws a 10-agent random scenario whose growing placement square never fits one agent: the
  // generator used to throw "no placement found after 100000 attempts" and end a training run (update 8145 of a
  // stage-2 run). Now it starts again from fresh draws of the same stream, deterministically.
  sim::ScenarioConfig cfg;
  cfg.family = sim::ScenarioFamily::kRandom;
  cfg.min_agents = 2;
  cfg.max_agents = 10;
  casrl::SplitMix64 rng(24678);
  sim::Scenario sc;
  REQUIRE_NOTHROW(sc = sim::generate_training_scenario(cfg, rng));
  REQUIRE(sc.kind == sim::ScenarioKind::kRandom);
  check_clearance(sc, cfg.clearance_m);
  for (const auto& a : sc.agents) {
    REQUIRE(std::isfinite(a.start_x));
    REQUIRE(std::isfinite(a.start_y));
    REQUIRE(std::isfinite(a.goal_x));
    REQUIRE(std::isfinite(a.goal_y));
  }
  casrl::SplitMix64 again(24678);
  const sim::Scenario sc2 = sim::generate_training_scenario(cfg, again);
  REQUIRE(sc2.agents.size() == sc.agents.size());
  for (std::size_t i = 0; i < sc.agents.size(); ++i) CHECK(sc2.agents[i].start_x == sc.agents[i].start_x);
}

TEST_CASE("the greedy share draws greedy agents that are not learning ones, and a zero share draws none", "[scenario]") {
  sim::ScenarioConfig with, without;
  // Ten agents: a scenario that drew no learning agent (one is then forced) is rare enough not to bias the share.
  with.min_agents = with.max_agents = without.min_agents = without.max_agents = 10;
  with.mix = sim::PolicyMix{0.05, 0.45, 0.05, 0.45};
  without.mix = sim::PolicyMix{0.05, 0.45, 0.05, 0.0};
  int greedy = 0, agents = 0;
  for (std::uint64_t k = 0; k < 300; ++k) {
    auto r1 = casrl::make_stream(17, {k});
    const auto s = sim::generate_training_scenario(with, r1);
    for (std::size_t i = 0; i < s.roles.size(); ++i) {
      ++agents;
      greedy += s.roles[i] == sim::AgentRole::kGreedy ? 1 : 0;
      if (s.roles[i] == sim::AgentRole::kGreedy) CHECK_FALSE(s.agents[i].learning);
    }
    for (const auto role : sim::generate_training_scenario(without, r1).roles) CHECK(role != sim::AgentRole::kGreedy);
  }
  CHECK(std::abs(static_cast<double>(greedy) / agents - 0.45) < 0.05);
}

TEST_CASE("a greedy-learning share flags that share of scenarios and leaves their agents and roles unchanged",
          "[scenario]") {
  sim::ScenarioConfig with, without;
  with.max_agents = without.max_agents = 10;
  with.greedy_learning_share = 0.3;
  int flagged = 0;
  const int scenarios = 1000;
  for (std::uint64_t k = 0; k < scenarios; ++k) {
    auto r1 = casrl::make_stream(23, {k});
    auto r2 = r1;
    const auto a = sim::generate_training_scenario(with, r1);
    const auto b = sim::generate_training_scenario(without, r2);
    flagged += a.greedy_learning ? 1 : 0;
    CHECK_FALSE(b.greedy_learning);
    REQUIRE(a.agents.size() == b.agents.size());
    CHECK(a.roles == b.roles);
    for (std::size_t i = 0; i < a.agents.size(); ++i) {
      CHECK(a.agents[i].start_x == b.agents[i].start_x);
      CHECK(a.agents[i].goal_y == b.agents[i].goal_y);
      CHECK(a.agents[i].radius_m == b.agents[i].radius_m);
    }
  }
  CHECK(std::abs(static_cast<double>(flagged) / scenarios - 0.3) < 0.05);
}

TEST_CASE("an agent-count exponent of 1 gives every N the same share of agents, 0 keeps the spec's uniform draw",
          "[scenario]") {
  sim::ScenarioConfig cfg;
  cfg.max_agents = 10;
  auto rng = casrl::make_stream(23, {0});
  auto copy = rng;
  // 0: the very draw of the spec (uniform_int), so runs from before the option continue bit for bit.
  for (int i = 0; i < 1000; ++i) REQUIRE(sim::draw_agent_count(cfg, rng) == copy.uniform_int(2, 10));

  const auto agent_shares = [&](double exponent) {
    cfg.agent_count_exponent = exponent;
    std::map<int, double> agents;
    double total = 0;
    for (int i = 0; i < 40000; ++i) {
      const int n = sim::draw_agent_count(cfg, rng);
      REQUIRE(n >= 2);
      REQUIRE(n <= 10);
      agents[n] += n;
      total += n;
    }
    for (auto& [n, a] : agents) a /= total;
    return agents;
  };
  const auto uniform = agent_shares(0.0);
  CHECK(std::abs(uniform.at(2) - 2.0 / 54) < 0.005);
  CHECK(std::abs(uniform.at(10) - 10.0 / 54) < 0.01);
  const auto per_agent = agent_shares(1.0);
  REQUIRE(per_agent.size() == 9);
  for (const auto& [n, share] : per_agent) CHECK(std::abs(share - 1.0 / 9) < 0.01);
}
