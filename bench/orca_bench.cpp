// Microbenchmark of casrl::orca::compute_velocities on the fixture scenes with N = 4 and N = 10 agents.
// Reports ns per agent decision (one agent's new velocity). Target: <= ~250 ns (N=4), ~450 ns (N=10).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "orca/orca.h"

namespace {

using casrl::orca::AgentState;
using casrl::orca::Vec2;

// All fixture scenes with exactly n agents (radius = rvo_radius, max speed = pref_speed).
std::vector<std::vector<AgentState>> load_scenes(std::size_t n) {
  std::ifstream in(std::string(CASRL_SHARED_DIR) + "/fixtures/orca_single_step.csv");
  std::vector<std::vector<AgentState>> all;
  std::string line;
  std::getline(in, line);
  long last = -1;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> f;
    while (std::getline(ss, cell, ',')) f.push_back(std::stod(cell));
    if (f.size() != 15) continue;
    if (static_cast<long>(f[0]) != last) {
      all.emplace_back();
      last = static_cast<long>(f[0]);
    }
    all.back().push_back(AgentState{{f[2], f[3]}, {f[4], f[5]}, {f[9], f[10]}, f[7], f[8]});
  }
  std::vector<std::vector<AgentState>> out;
  for (auto& s : all) {
    if (s.size() == n) out.push_back(std::move(s));
  }
  return out;
}

void BM_OrcaComputeVelocities(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const auto scenes = load_scenes(n);
  if (scenes.empty()) {
    state.SkipWithError("fixture not found");
    return;
  }
  casrl::orca::Params p;
  p.time_step_s = static_cast<double>(0.2f);
  casrl::orca::Workspace ws;
  std::vector<Vec2> out(n);
  std::size_t k = 0;
  for (auto _ : state) {
    casrl::orca::compute_velocities(scenes[k], p, out, ws);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
    k = k + 1 == scenes.size() ? 0 : k + 1;
  }
  const auto decisions = static_cast<double>(state.iterations()) * static_cast<double>(n);
  state.counters["ns_per_decision"] =
      benchmark::Counter(decisions, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["decisions_per_s"] = benchmark::Counter(decisions, benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_OrcaComputeVelocities)->Arg(4)->Arg(10);

BENCHMARK_MAIN();
