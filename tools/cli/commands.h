#pragma once
// Subcommands of the `casrl` CLI. Each cmd_*.cpp defines one add_*_command; main.cpp registers them.
// A command reports failure by throwing casrl::Error (or a subclass that sets the exit code).
#include <CLI/CLI.hpp>

#include "eval/harness.h"
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace casrl::cli {

void add_nn_command(CLI::App& app);
void add_eval_command(CLI::App& app);
void add_bench_command(CLI::App& app);
void add_train_command(CLI::App& app);
void add_bc_command(CLI::App& app);  // cmd_bc.cpp
void add_demo_command(CLI::App& app);
void add_ckpt_command(CLI::App& app);
void add_plot_command(CLI::App& app);
void add_energy_command(CLI::App& app);
void add_fleet_command(CLI::App& app);
void add_monitor_command(CLI::App& app);
void add_scenario_command(CLI::App& app);
void add_testcases_command(CLI::App& app);
void add_chaos_command(CLI::App& app);
void add_serve_command(CLI::App& app);     // cmd_serve.cpp
void add_robots_command(CLI::App& app);    // cmd_robots.cpp
void add_security_command(CLI::App& app);

// `casrl bench fleet | dds | dds-peer` (cmd_bench_dds.cpp).
struct DdsBenchArgs {
  std::string preset = "cpu";
  std::vector<std::string> overrides;
  std::int64_t updates = 30;
  std::vector<int> workers = {1, 2, 4};
  int peers = 4;
  int versions = 8;
  double seconds = 5;
  std::size_t batch_kib = 128;
  int domain = 97;
  std::string role;
  int id = 1;
  std::string out_dir;
  int prefetch = 0;
  int reps = 3;
  double rate = 0;
  std::int64_t start_ns = 0;  // dds-peer (internal): CLOCK_MONOTONIC time at which every trajectory peer starts
  std::string secure;  // fleet/dds/serve: also measure the DDS-Security fleet (credentials folder), side by side
  std::string baseline;  // train: casrl binary to compare against
  std::string commit;    // train: or a commit of this checkout, built in a temporary folder
};
void run_dds_bench(const std::string& what, const DdsBenchArgs& a);
// `casrl bench serve` (cmd_bench_serve.cpp).
void run_serve_bench(const std::string& preset, const std::string& checkpoint, const std::vector<int>& robots, int reps,
                     double seconds, int domain, double window_us, const std::string& secure = "", double quiet_us = 50);

// Path of a casrl executable built beside this one (casrl-learner, casrl-worker): the same folder, then the
// build tree's process folders. Throws Error naming the places looked in.
std::string find_sibling_exe(const std::string& name);
// Path of a system tool (ip, fast-discovery-server) on the PATH or in /usr/sbin, /sbin; empty when absent.
std::string find_system_exe(const std::string& name);

// "2,3,4" -> {2, 3, 4}; UsageError naming `what` for an empty list or an item that is not a non-negative integer.
std::vector<int> parse_int_list(const std::string& s, const char* what);

// How a learned policy picks its action: the arg-max (spec §2.2, Table I; the default) or a draw from its
// probabilities, one seeded stream per case (`casrl eval --actions sampled --seed S`, a diagnostic).
struct ActionChoice {
  bool sampled = false;
  std::uint64_t seed = 1;
};

// The --policy of eval / demo: "orca", "noncoop", "static" or "ckpt:PATH" (learned policy, greedy unless
// `choice.sampled`; a UsageError for sampled actions of a scripted policy).
eval::PolicyFactory make_policy_factory(const std::string& spec, const ActionChoice& choice = {});
// File-name-safe label of a --policy: "orca", "ckpt:models/x.ckpt" -> "ckpt_x", sampled -> "ckpt_x_sampled_s1".
std::string policy_file_label(const std::string& spec, const ActionChoice& choice = {});

// `casrl fleet submit` and `casrl fleet status` (cmd_fleet_submit.cpp), registered under `fleet`.
void add_fleet_submit_commands(CLI::App& fleet);
// `casrl deploy k8s` (cmd_deploy_k8s.cpp).
void add_deploy_command(CLI::App& app);
// `casrl health` (cmd_health.cpp).
void add_health_command(CLI::App& app);

// Scenarios of K workers sharing a configuration's ppo.num_envs (worker i gets its part, at least 1).
std::vector<int> worker_env_shares(int envs, int workers);
// The current UTC time as YYYYMMDD-HHMMSS (default run-folder names).
std::string utc_stamp();
// 'text' for a POSIX shell.
std::string shell_quote(const std::string& s);
// Runs argv (no shell) under timeout(1), capturing stdout and stderr.
struct CommandResult {
  int exit_code = 0;
  std::string output;
};
CommandResult run_command(const std::vector<std::string>& argv, double timeout_s);
// An installed data file (PREFIX/share/casrl/REL), else the source tree's deploy/REL. Throws Error naming both.
std::filesystem::path find_data_file(const std::string& rel);

// The shared/ folder (test cases, fixtures): $CASRL_SHARED, else the compile-time default beside the repo.
std::filesystem::path shared_dir();

}  // namespace casrl::cli
