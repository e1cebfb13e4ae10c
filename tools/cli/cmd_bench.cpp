// `casrl bench sim`: simulator throughput (agent-steps per second, one thread), medians over repetitions.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <sstream>

#include "commands.h"
#include "core/error.h"
#include "eval/harness.h"
#include "sim/baseline_policies.h"
#include "sim/testcases.h"

namespace casrl::cli {

namespace {

struct BenchArgs {
  std::string what = "sim";
  int reps = 5;
  double min_seconds = 0.5;
  std::string agents = "4,10";
};

struct Measurement {
  double agent_steps_per_s;
  double env_steps_per_s;
};

// Runs all cases (as the Table I harness does) until min_seconds have passed; counts env steps x N.
Measurement measure(const std::vector<sim::TestCase>& cases, sim::Policy& policy, double min_seconds) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  std::int64_t env_steps = 0;
  std::int64_t agent_steps = 0;
  double el = 0;
  do {
    for (const auto& tc : cases) {
      const eval::CaseRecord r = eval::run_case(tc, policy, eval::Protocol::kTable1);
      env_steps += r.steps;
      agent_steps += static_cast<std::int64_t>(r.steps) * static_cast<std::int64_t>(tc.agents.size());
    }
    el = std::chrono::duration<double>(clock::now() - t0).count();
  } while (el < min_seconds);
  return {static_cast<double>(agent_steps) / el, static_cast<double>(env_steps) / el};
}

void run_bench(const BenchArgs& a) {
  if (a.what != "sim") throw UsageError("unknown benchmark '" + a.what + "' (expected: sim, fleet, dds)");
  const auto dir = shared_dir() / "data" / "testcases";
  fmt::print("simulator throughput, single thread, Table I protocol over the 500-case sets; median of {} runs\n",
             a.reps);
  fmt::print("{:<9} {:>3} {:>16} {:>14} {:>10}\n", "policy", "N", "agent-steps/s", "env-steps/s", "spread");
  std::stringstream ss(a.agents);
  std::string item;
  std::vector<int> ns;
  while (std::getline(ss, item, ',')) ns.push_back(std::stoi(item));
  for (const std::string pol : {"noncoop", "orca"}) {
    for (int n : ns) {
      const auto cases = sim::load_test_cases(sim::test_case_path(dir, n));
      auto policy = eval::policy_factory(pol)();
      std::vector<double> rates;
      std::vector<double> env_rates;
      measure(cases, *policy, 0.05);  // warm-up
      for (int r = 0; r < a.reps; ++r) {
        const Measurement m = measure(cases, *policy, a.min_seconds);
        rates.push_back(m.agent_steps_per_s);
        env_rates.push_back(m.env_steps_per_s);
      }
      std::sort(rates.begin(), rates.end());
      std::sort(env_rates.begin(), env_rates.end());
      const double med = rates[rates.size() / 2];
      fmt::print("{:<9} {:>3} {:>16.0f} {:>14.0f} {:>9.1f}%\n", pol, n, med, env_rates[env_rates.size() / 2],
                 100.0 * (rates.back() - rates.front()) / med);
    }
  }
}

// A count or length that must be positive (zero would run nothing and exit 0), its default shown in --help.
CLI::Option* positive(CLI::Option* option) { return option->check(CLI::PositiveNumber)->capture_default_str(); }

}  // namespace

void add_bench_command(CLI::App& app) {
  auto args = std::make_shared<BenchArgs>();
  auto dds = std::make_shared<DdsBenchArgs>();
  CLI::App* sub = app.add_subcommand("bench", "Benchmarks (prints results): sim | train | fleet | dds | serve");
  sub->add_option("what", args->what, "sim | train (samples/s vs --baseline/--commit) | fleet (learner samples/s over DDS vs in process) | dds (weights, trajectories)")
      ->capture_default_str();
  sub->add_option("--preset", dds->preset, "fleet/dds: configuration preset (dds: weights of this preset)")
      ->capture_default_str();
  sub->add_option("--set", dds->overrides, "fleet: configuration override (repeatable)");
  positive(sub->add_option("--updates", dds->updates, "fleet: updates per configuration"));
  positive(sub->add_option("--workers", dds->workers, "fleet: worker counts; dds: trajectory publisher counts")
               ->delimiter(','));
  positive(sub->add_option("--peers", dds->peers, "dds: weight subscriber processes"));
  positive(sub->add_option("--versions", dds->versions, "dds: weight versions published"));
  positive(sub->add_option("--seconds", dds->seconds, "dds: trajectory run length"));
  positive(sub->add_option("--batch-kib", dds->batch_kib, "dds: trajectory batch size"));
  sub->add_option("--rate", dds->rate, "dds: transitions/s per trajectory publisher (0: flat out)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub->add_option("--domain", dds->domain, "fleet/dds: DDS domain of the benchmark processes")->capture_default_str();
  sub->add_option("--out", dds->out_dir, "fleet: folder for the runs and logs (default: a temporary folder)");
  sub->add_option("--secure", dds->secure,
                  "fleet/dds/serve: credentials folder (casrl security init --workers >= max K); adds secured runs "
                  "interleaved with the plain ones (serve: a secured server on --domain + 1)");
  sub->add_option("--prefetch", dds->prefetch, "fleet: the fleet's --prefetch")->capture_default_str();
  sub->add_option("--baseline", dds->baseline, "train: casrl binary to compare this build against");
  sub->add_option("--commit", dds->commit, "train: commit to compare against, built in a temporary folder");
  sub->add_option("--role", dds->role, "dds-peer (internal): weights | traj");
  sub->add_option("--id", dds->id, "dds-peer (internal): publisher id");
  sub->add_option("--start-ns", dds->start_ns, "dds-peer (internal): monotonic clock time of the common start");
  positive(sub->add_option("--reps", args->reps, "Repetitions (median reported)"));
  positive(sub->add_option("--fleet-reps", dds->reps, "fleet/train: interleaved repetitions"));
  positive(sub->add_option("--min-seconds", args->min_seconds, "Minimum time per repetition"));
  sub->add_option("--agents", args->agents, "Agent counts")->capture_default_str();
  auto robots = std::make_shared<std::string>("1,4,32,128");
  auto window_us = std::make_shared<double>(200);
  auto serve_ckpt = std::make_shared<std::string>("models/casrl-cpu.ckpt");
  sub->add_option("--checkpoint", *serve_ckpt, "serve: checkpoint to serve with --preset cpu, the default (other presets: untrained weights of their widths)")
      ->capture_default_str();
  sub->add_option("--robots", *robots, "serve: robot counts")->capture_default_str();
  sub->add_option("--batch-window-us", *window_us, "serve: the server's batch window")->capture_default_str();
  auto quiet_us = std::make_shared<double>(50);
  sub->add_option("--batch-quiet-us", *quiet_us, "serve: the server closes a batch after this long without requests")
      ->capture_default_str();
  sub->callback([args, dds, robots, window_us, quiet_us, serve_ckpt] {
    if (args->what == "serve") {
      run_serve_bench(dds->preset, *serve_ckpt, parse_int_list(*robots, "--robots"), args->reps, dds->seconds,
                      dds->domain, *window_us, dds->secure, *quiet_us);
    } else if (args->what == "sim") {
      run_bench(*args);
    } else {
      run_dds_bench(args->what, *dds);
    }
  });
}

}  // namespace casrl::cli
