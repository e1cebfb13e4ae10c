#pragma once
// The Table I evaluation harness (spec §2, decision D2): every agent of a case runs the policy under test,
// starting at rest facing its goal; the episode ends when every agent is done.
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "sim/policy.h"
#include "sim/testcases.h"

namespace casrl::eval {

enum class Protocol { kTable1, kPaperCasrl };
Protocol parse_protocol(const std::string& s);  // "table1" | "paper-casrl"; UsageError otherwise
const char* to_string(Protocol p);
// World settings of a protocol: dt 0.2 s, goal 0.2 m, budget max(ratio x straight-line time, dt) with
// ratio 10 (table1) or 5 (paper-casrl), episode over when all agents are done.
sim::WorldConfig world_config(Protocol p);

// Makes one policy instance (each worker thread gets its own).
using PolicyFactory = std::function<std::unique_ptr<sim::Policy>()>;

// Builds the factory for a --policy value: "orca", "noncoop", "static". "ckpt:PATH" is reserved for learned
// policies; anything else is a UsageError naming the accepted values.
PolicyFactory policy_factory(const std::string& spec);

// Positions of every agent after every step (index 0 = start), for drawing.
struct Trajectory {
  std::vector<sim::AgentSpec> agents;
  std::vector<std::vector<double>> x, y;  // [step][agent]
  std::vector<int> collision_step;       // per agent, -1 if never
  std::vector<int> goal_step;            // per agent, -1 if never
};

CaseRecord run_case(const sim::TestCase& tc, sim::Policy& policy, Protocol protocol, Trajectory* traj = nullptr);

struct EvalOptions {
  Protocol protocol = Protocol::kTable1;
  int threads = 0;            // 0: hardware concurrency
  bool show_progress = true;
  std::string progress_label = "eval";
};

// Runs every case (in parallel over cases; results in case order).
std::vector<CaseRecord> run_cases(const std::vector<sim::TestCase>& cases, const PolicyFactory& factory,
                                  const EvalOptions& opt);

}  // namespace casrl::eval
