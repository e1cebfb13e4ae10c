#pragma once
// Per-case evaluation records and the Table I metrics of spec §2.4 (double counting included).
#include <filesystem>
#include <string>
#include <vector>

namespace casrl::eval {

// A stuck agent that has not moved for this long before its time ran out is "frozen": with greedy actions in a
// world that stands still too, the policy sees the same observation every step and never moves again.
inline constexpr double kFrozenWindowS = 10.0;

struct CaseRecord {
  int case_index = 0;
  int steps = 0;
  bool collision = false;    // some agent ended in collision
  bool all_at_goal = false;  // every agent reached its goal
  bool any_stuck = false;    // some agent neither collided nor reached its goal (timed out)
  int stuck_agents = 0;   // agents that neither collided nor reached their goal
  int frozen_agents = 0;  // of those, the ones that did not move in the last kFrozenWindowS of their budget
  std::vector<double> time_to_goal_s;        // agent clock when it became done
  std::vector<double> extra_time_to_goal_s;  // time_to_goal - straight-line time

  const char* outcome() const { return collision ? "collision" : (all_at_goal ? "all_at_goal" : "stuck"); }
};

struct Table1Metrics {
  int cases = 0;
  int collisions = 0;
  int stuck = 0;
  int both = 0;       // counted in both (double counting of spec 2.4)
  int successes = 0;  // all_at_goal cases
  int stuck_agents = 0, frozen_agents = 0;  // summed over the cases
  double pct_collisions = 0, pct_stuck = 0, pct_failures = 0;
  double etg_p50 = 0, etg_p75 = 0, etg_p90 = 0;  // NaN when there is no successful case
};

Table1Metrics compute_table1(const std::vector<CaseRecord>& records);

// numpy.percentile(values, q) with the default linear interpolation; NaN for an empty set.
double percentile_linear(std::vector<double> values, double q);

// Writes the per-case CSV (case,steps,collision,all_at_goal,any_stuck,outcome,stuck_agents,frozen_agents,
// time_to_goal_0..,extra_time_to_goal_0..) atomically.
void write_records_csv(const std::filesystem::path& path, const std::vector<CaseRecord>& records);

// Reads per-case records from a CSV with at least the columns above (stuck_agents and frozen_agents are optional:
// the authors' published files in shared/data/paper_eval have none, and extra columns of theirs). Throws
// InputError naming file and line.
std::vector<CaseRecord> read_records_csv(const std::filesystem::path& path);

}  // namespace casrl::eval
