// Table I metrics (spec §2.4): the authors' published per-case results reproduce the recomputed table.
#include <catch2/catch.hpp>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fmt/format.h>

#include "eval/metrics.h"

namespace fs = std::filesystem;
namespace ev = casrl::eval;

namespace {

const fs::path kPaper = fs::path(CASRL_SHARED_DIR) / "data" / "paper_eval";

struct Row {
  const char* policy;
  int n;
  double fail, coll, stuck;
  int both, success;
  double p50, p75, p90;
};

// Spec §2.4 (recomputed from the shipped per-case results).
const Row kRows[] = {
    {"SpikGTrAN_DPPO_DC", 2, 0.4, 0.0, 0.4, 0, 498, 0.525, 1.085, 1.906},
    {"SpikGTrAN_DPPO_DC", 10, 14.0, 3.8, 10.2, 11, 441, 1.109, 1.453, 1.765},
    {"RVO", 6, 21.2, 16.8, 4.4, 7, 401, 2.241, 3.920, 10.778},
    {"RVO", 10, 33.2, 23.4, 9.8, 15, 349, 2.743, 4.086, 5.878},
    {"CADRL", 8, 21.8, 8.6, 13.2, 12, 403, 1.295, 1.733, 2.253},
    {"GA3C_CADRL", 10, 10.0, 5.8, 4.2, 2, 452, 1.837, 2.335, 2.831},
};

}  // namespace

TEST_CASE("published per-case results reproduce Table I to the third decimal", "[metrics]") {
  for (const Row& r : kRows) {
    const auto recs = ev::read_records_csv(kPaper / fmt::format("{}_agents_{:02d}.csv", r.policy, r.n));
    const ev::Table1Metrics m = ev::compute_table1(recs);
    INFO(r.policy << " N=" << r.n);
    CHECK(m.cases == 500);
    CHECK(m.pct_failures == Approx(r.fail).margin(1e-9));
    CHECK(m.pct_collisions == Approx(r.coll).margin(1e-9));
    CHECK(m.pct_stuck == Approx(r.stuck).margin(1e-9));
    CHECK(m.both == r.both);
    CHECK(m.successes == r.success);
    CHECK(std::round(m.etg_p50 * 1000) / 1000 == Approx(r.p50).margin(1e-9));
    CHECK(std::round(m.etg_p75 * 1000) / 1000 == Approx(r.p75).margin(1e-9));
    CHECK(std::round(m.etg_p90 * 1000) / 1000 == Approx(r.p90).margin(1e-9));
  }
}

TEST_CASE("percentile uses numpy's linear interpolation", "[metrics]") {
  CHECK(ev::percentile_linear({1, 2, 3, 4}, 50) == 2.5);
  CHECK(ev::percentile_linear({4, 1, 3, 2}, 90) == Approx(3.7));
  CHECK(ev::percentile_linear({7}, 75) == 7);
  CHECK(std::isnan(ev::percentile_linear({}, 50)));
}

TEST_CASE("a case with a collision and a timeout counts in both", "[metrics]") {
  ev::CaseRecord both;
  both.collision = true;
  both.any_stuck = true;
  both.time_to_goal_s = {1, 2};
  both.extra_time_to_goal_s = {0.1, 0.2};
  ev::CaseRecord ok;
  ok.all_at_goal = true;
  ok.time_to_goal_s = {1, 2};
  ok.extra_time_to_goal_s = {0.5, 1.5};
  const auto m = ev::compute_table1({both, ok});
  CHECK(m.pct_collisions == 50.0);
  CHECK(m.pct_stuck == 50.0);
  CHECK(m.pct_failures == 100.0);
  CHECK(m.both == 1);
  CHECK(m.successes == 1);
  CHECK(m.etg_p50 == 1.0);  // mean over agents of the only successful case
}

TEST_CASE("records round-trip through the CSV writer", "[metrics]") {
  ev::CaseRecord r;
  r.case_index = 3;
  r.steps = 17;
  r.any_stuck = true;
  r.stuck_agents = 2;
  r.frozen_agents = 1;
  r.time_to_goal_s = {3.4000000000000008, 0.2};
  r.extra_time_to_goal_s = {0.1234567890123456789, -0.05};
  const fs::path p = fs::temp_directory_path() / ("casrl_rec_" + std::to_string(::getpid()) + ".csv");
  ev::write_records_csv(p, {r});
  const auto back = ev::read_records_csv(p);
  REQUIRE(back.size() == 1);
  CHECK(back[0].case_index == 3);
  CHECK(back[0].steps == 17);
  CHECK(back[0].any_stuck);
  CHECK(back[0].stuck_agents == 2);
  CHECK(back[0].frozen_agents == 1);
  CHECK(back[0].time_to_goal_s == r.time_to_goal_s);
  CHECK(back[0].extra_time_to_goal_s == r.extra_time_to_goal_s);
  fs::remove(p);
}
