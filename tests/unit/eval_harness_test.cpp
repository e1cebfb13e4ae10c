// The Table I harness's count of stuck agents and of the frozen ones among them (no translation in the last
// kFrozenWindowS of their budget), with scripted policies whose behaviour at the end of the budget is known.
#include <catch2/catch.hpp>

#include <cmath>

#include "eval/harness.h"

namespace ev = casrl::eval;
namespace sim = casrl::sim;

namespace {

// Circles at full speed (never reaches its goal) until its remaining time drops below `stop_before_s`, then
// stands still.
class CircleThenStop final : public sim::Policy {
 public:
  explicit CircleThenStop(double stop_before_s) : stop_before_s_(stop_before_s) {}
  std::string name() const override { return "circle-then-stop"; }
  void decide(const sim::World& world, std::span<const int> agents, std::span<sim::Action> actions) override {
    for (std::size_t k = 0; k < agents.size(); ++k) {
      const sim::Agent& a = world.agent(agents[k]);
      actions[k] = a.time_remaining_s < stop_before_s_ ? sim::Action{0.0, 0.0, false}
                                                       : sim::Action{a.pref_speed_mps, M_PI / 6, false};
    }
  }

 private:
  double stop_before_s_;
};

// Two agents far apart, each with a goal 8 m away: a budget of 10 x 8 s, and no encounter.
sim::TestCase far_apart() {
  sim::TestCase tc;
  tc.index = 7;
  for (const double y : {-20.0, 20.0}) {
    sim::AgentSpec a;
    a.start_x = -4;
    a.start_y = y;
    a.goal_x = 4;
    a.goal_y = y;
    a.pref_speed_mps = 1.0;
    a.radius_m = 0.5;
    tc.agents.push_back(a);
  }
  return tc;
}

}  // namespace

TEST_CASE("a stuck agent that stood still for the last 10 s of its budget counts as frozen", "[eval][harness]") {
  const sim::TestCase tc = far_apart();
  struct Row {
    double stop_before_s;
    int frozen;
  };
  // 0: never stops; 5 s still is inside the window; 15 s still is beyond it.
  for (const Row row : {Row{0.0, 0}, Row{5.0, 0}, Row{15.0, 2}}) {
    CircleThenStop policy(row.stop_before_s);
    const ev::CaseRecord r = ev::run_case(tc, policy, ev::Protocol::kTable1);
    INFO("stops " << row.stop_before_s << " s before the end");
    CHECK(r.any_stuck);
    CHECK_FALSE(r.collision);
    CHECK(r.stuck_agents == 2);
    CHECK(r.frozen_agents == row.frozen);
  }
}

TEST_CASE("agents at their goal are neither stuck nor frozen, however long they stand there", "[eval][harness]") {
  const sim::TestCase tc = far_apart();
  auto noncoop = ev::policy_factory("noncoop")();
  const ev::CaseRecord r = ev::run_case(tc, *noncoop, ev::Protocol::kTable1);
  CHECK(r.all_at_goal);
  CHECK(r.stuck_agents == 0);
  CHECK(r.frozen_agents == 0);
  const ev::Table1Metrics m = ev::compute_table1({r, r});
  CHECK(m.stuck_agents == 0);
}
