// ORCA through the Table I harness (spec §1.10, §2.4) against the authors' published results: every
// Table I cell within the round-off band of spec §1.10 (±0.2 points of failures, ±0.1 s of extra time),
// and per-case outcomes agreeing with the published RVO files (at most 3 flips per N).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "eval/harness.h"
#include "eval/metrics.h"
#include "sim/testcases.h"

namespace {

namespace eval = casrl::eval;
namespace sim = casrl::sim;

// Spec §2.4, "ORCA (RVO)" rows recomputed from the shipped pickles (not the truncated paper print).
struct PublishedCell {
  int n;
  double pct_failures;
  double etg_p50, etg_p75, etg_p90;
};
constexpr PublishedCell kPublished[] = {
    {2, 4.4, 0.534, 1.058, 3.045},  {3, 11.0, 0.965, 1.519, 2.333}, {4, 12.4, 1.466, 2.423, 4.349},
    {6, 21.2, 2.241, 3.920, 10.778}, {8, 27.0, 2.804, 4.349, 6.946}, {10, 33.2, 2.743, 4.086, 5.878},
};
// The published values carry 3 decimals, so the band gets half a unit of the last digit on top.
constexpr double kFailBandPts = 0.2 + 1e-9;
constexpr double kEtgBandS = 0.1 + 0.0005;
constexpr int kMaxFlips = 3;
// Spec §1.10: round-off alone changes some agent's time in up to 24 cases per 500.
constexpr int kMaxTimeDiffCases = 24;

std::string published_path(int n) {
  return std::string(CASRL_SHARED_DIR "/data/paper_eval/RVO_agents_") + (n < 10 ? "0" : "") + std::to_string(n) +
         ".csv";
}

}  // namespace

TEST_CASE("eval: ORCA Table I and per-case outcomes match the published RVO results", "[eval][integration]") {
  const eval::PolicyFactory factory = eval::policy_factory("orca");
  for (const PublishedCell& pub : kPublished) {
    const int n = pub.n;
    INFO("N = " << n);
    const auto cases = sim::load_test_cases(sim::test_case_path(CASRL_SHARED_DIR "/data/testcases", n));
    eval::EvalOptions opt;
    opt.show_progress = false;
    const std::vector<eval::CaseRecord> ours = eval::run_cases(cases, factory, opt);
    const std::vector<eval::CaseRecord> theirs =
        eval::read_records_csv(published_path(n));
    REQUIRE(ours.size() == theirs.size());

    const eval::Table1Metrics m = eval::compute_table1(ours);
    CHECK(std::fabs(m.pct_failures - pub.pct_failures) <= kFailBandPts);
    CHECK(std::fabs(m.etg_p50 - pub.etg_p50) <= kEtgBandS);
    CHECK(std::fabs(m.etg_p75 - pub.etg_p75) <= kEtgBandS);
    CHECK(std::fabs(m.etg_p90 - pub.etg_p90) <= kEtgBandS);

    int flips = 0;
    int time_diff = 0;
    for (std::size_t c = 0; c < ours.size(); ++c) {
      const eval::CaseRecord& a = ours[c];
      const eval::CaseRecord& b = theirs[c];
      REQUIRE(a.case_index == b.case_index);
      REQUIRE(a.time_to_goal_s.size() == b.time_to_goal_s.size());
      if (std::string(a.outcome()) != b.outcome()) ++flips;
      for (std::size_t i = 0; i < a.time_to_goal_s.size(); ++i) {
        // Both clocks are sums of 0.2 s steps, so equal step counts give equal values.
        if (std::fabs(a.time_to_goal_s[i] - b.time_to_goal_s[i]) > 1e-9) {
          ++time_diff;
          break;
        }
      }
    }
    std::printf("eval_table1 ORCA N=%2d: fail %.3f (pub %.1f) | etg %.3f / %.3f / %.3f (pub %.3f / %.3f / %.3f) | "
                "%d outcome flips, %d cases with other times\n",
                n, m.pct_failures, pub.pct_failures, m.etg_p50, m.etg_p75, m.etg_p90, pub.etg_p50, pub.etg_p75,
                pub.etg_p90, flips, time_diff);
    CHECK(flips <= kMaxFlips);
    CHECK(time_diff <= kMaxTimeDiffCases);
  }
}
