#pragma once
// Loader for the 500-case benchmark sets (shared/data/testcases/agents_NN.csv).
#include <filesystem>
#include <vector>

#include "sim/world.h"

namespace casrl::sim {

struct TestCase {
  int index = 0;
  std::vector<AgentSpec> agents;  // heading faces the goal, at rest (evaluation set-up, spec 2.2)
};

// Reads a CSV with header case,agent,start_x,start_y,goal_x,goal_y,pref_speed,radius.
// Throws InputError naming the file and line for a missing file, bad header, wrong column count,
// non-numeric or non-finite field, or out-of-order case/agent indices.
std::vector<TestCase> load_test_cases(const std::filesystem::path& csv_path);

// Path of the set for N agents inside `testcase_dir` (agents_NN.csv).
std::filesystem::path test_case_path(const std::filesystem::path& testcase_dir, int n_agents);

}  // namespace casrl::sim
