// `casrl fleet submit --slurm`: fills in deploy/slurm/fleet.sbatch for a fleet (run folder with the settings, the
// QoS file and the script) and submits it with sbatch; `casrl fleet status JOBID`: the job's Slurm state next to
// the monitor's view of its fleet (through the job's Discovery Server).
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <regex>
#include <sstream>

#include "commands.h"
#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/signals.h"
#include "core/teardown_deadline.h"
#include "qos_profiles.h"
#include "transport/dds.h"
#include "transport/monitor.h"
#include "transport/process_options.h"

namespace casrl::cli {

namespace fs = std::filesystem;

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  return out + "'";
}

CommandResult run_command(const std::vector<std::string>& argv, double timeout_s) {
  std::string cmd = fmt::format("timeout {:.0f}", timeout_s);
  for (const auto& a : argv) cmd += " " + shell_quote(a);
  cmd += " 2>&1";
  CommandResult r;
  FILE* f = ::popen(cmd.c_str(), "r");
  if (f == nullptr) throw Error("cannot run " + argv.at(0));
  std::array<char, 4096> buf{};
  std::size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) r.output.append(buf.data(), n);
  const int st = ::pclose(f);
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  return r;
}

fs::path find_data_file(const std::string& rel) {
  std::error_code ec;
  const fs::path dir = fs::read_symlink("/proc/self/exe", ec).parent_path();
  const std::vector<fs::path> candidates = {dir / ".." / "share" / "casrl" / rel, fs::path(CASRL_SOURCE_DIR) / "deploy" / rel};
  for (const auto& c : candidates) {
    if (fs::exists(c)) return fs::weakly_canonical(c);
  }
  std::string where;
  for (const auto& c : candidates) where += " " + c.string();
  throw Error(rel + " not found (looked in" + where + ")");
}

std::string utc_stamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%d-%H%M%S", &tm);
  return buf;
}

std::vector<int> worker_env_shares(int envs, int workers) {
  std::vector<int> out;
  for (int i = 1; i <= workers; ++i) out.push_back(std::max(1, envs / workers + (i <= envs % workers ? 1 : 0)));
  return out;
}

namespace {

struct SubmitArgs {
  bool slurm = false;
  int nodes = 1;
  int workers = 4;
  std::string time;
  std::string partition;
  transport::ProcessOptions common;  // --preset/--config/--set, --domain, --run-dir
  std::int64_t updates = -1;
  double minutes = 0;
  int discovery_port = 11811;
  int worker_restarts = 5;
  int learner_restarts = 3;
  bool share_cpus = false;
  std::string qos_file;
  bool dry_run = false;
  std::vector<std::string> sbatch_args;
};

std::string bash_array(const std::vector<std::string>& v) {
  std::string o = "(";
  for (std::size_t i = 0; i < v.size(); ++i) o += (i ? " " : "") + shell_quote(v[i]);
  return o + ")";
}

void run_submit(const SubmitArgs& a) {
  if (!a.slurm) throw UsageError("fleet submit: give --slurm (the only scheduler casrl submits to so far)");
  if (a.workers < 1 || a.workers > 1024) throw UsageError("--workers must be in [1, 1024]");
  if (a.nodes < 1 || a.nodes > 1024) throw UsageError("--nodes must be in [1, 1024]");
  if (a.discovery_port < 1 || a.discovery_port > 65535) throw UsageError("--discovery-port must be in [1, 65535]");
  if (a.worker_restarts < 0) throw UsageError("--worker-restarts must be >= 0");
  if (a.learner_restarts < 0) throw UsageError("--learner-restarts must be >= 0");
  // Everything a job could fail on later is checked here, before anything is queued.
  const config::TrainConfig cfg = a.common.compose();
  const int domain = a.common.resolved_domain();
  const fs::path run_dir = fs::absolute(a.common.run_dir.empty() ? "runs/slurm-" + a.common.preset + "-" + utc_stamp()
                                                                 : a.common.run_dir)
                               .lexically_normal();
  ensure_writable_dir(run_dir);
  const fs::path bin_dir = fs::path(find_sibling_exe("casrl-learner")).parent_path();
  const fs::path worker_dir = fs::path(find_sibling_exe("casrl-worker")).parent_path();

  // What travels with the job: the script, the QoS file, the configuration file, the settings.
  const fs::path script = run_dir / "fleet.sbatch";
  write_file_atomic(script, read_file(find_data_file("slurm/fleet.sbatch")));
  fs::permissions(script, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add);
  std::string qos;
  if (!a.qos_file.empty()) {
    qos = read_file(a.qos_file);
  } else if (const char* env = std::getenv("CASRL_QOS_FILE"); env != nullptr && *env != '\0') {
    qos = read_file(env);
  } else {
    qos = wire::kQosProfilesXml;
  }
  write_file_atomic(run_dir / "casrl_qos.xml", qos);
  // The job's processes read the configuration file from the run folder (it travels with the job).
  transport::ProcessOptions travelling = a.common;
  if (!a.common.config_file.empty()) {
    write_file_atomic(run_dir / "submit-config.txt", read_file(a.common.config_file));
    travelling.config_file = (run_dir / "submit-config.txt").string();
  }
  const std::vector<std::string> process_args = travelling.config_args();
  std::vector<std::string> learner_args;
  if (a.updates >= 0) learner_args.insert(learner_args.end(), {"--updates", std::to_string(a.updates)});
  if (a.minutes > 0) learner_args.insert(learner_args.end(), {"--minutes", fmt::format("{}", a.minutes)});
  std::vector<std::string> envs;
  for (int e : worker_env_shares(cfg.ppo().num_envs(), a.workers)) envs.push_back(std::to_string(e));

  // casrl-learner and casrl-worker from one folder (installed), else each from its build folder.
  std::string env_file = "# Written by `casrl fleet submit`; read by fleet.sbatch (see there).\n";
  env_file += fmt::format("CASRL_BIN_DIR={}\n", shell_quote(bin_dir == worker_dir ? bin_dir.string() : ""));
  env_file += fmt::format("CASRL_WORKERS={}\nCASRL_DOMAIN={}\nCASRL_DS_PORT={}\nCASRL_WORKER_RESTARTS={}\n", a.workers,
                          domain, a.discovery_port, a.worker_restarts);
  env_file += fmt::format("CASRL_LEARNER_RESTARTS={}\n", a.learner_restarts);
  env_file += fmt::format("CASRL_SLURM_OVERLAP={}\n", a.share_cpus ? 1 : 0);
  env_file += fmt::format("CASRL_PROCESS_ARGS={}\nCASRL_LEARNER_ARGS={}\nCASRL_WORKER_ENVS={}\n", bash_array(process_args),
                          bash_array(learner_args), bash_array(envs));
  if (bin_dir != worker_dir) {
    // Build tree: the learner and worker live in their own folders.
    env_file += fmt::format("PATH={}:{}:\"$PATH\"\n", shell_quote(bin_dir.string()), shell_quote(worker_dir.string()));
  }
  write_file_atomic(run_dir / "fleet.env", env_file);

  // One task per process (discovery server, learner, K workers); --share-cpus lets them share fewer CPUs.
  std::vector<std::string> sbatch = {"sbatch", "--parsable", "--chdir=" + run_dir.string(),
                                     "--output=" + (run_dir / "slurm-%j.out").string(),
                                     fmt::format("--nodes={}", a.nodes), fmt::format("--ntasks={}", a.workers + 2)};
  if (!a.time.empty()) sbatch.push_back("--time=" + a.time);
  if (!a.partition.empty()) sbatch.push_back("--partition=" + a.partition);
  if (a.share_cpus) sbatch.push_back("--overcommit");
  sbatch.insert(sbatch.end(), a.sbatch_args.begin(), a.sbatch_args.end());
  sbatch.insert(sbatch.end(), {script.string(), run_dir.string()});
  std::string line;
  for (const auto& s : sbatch) line += (line.empty() ? "" : " ") + shell_quote(s);
  write_file_atomic(run_dir / "submit.sh", "#!/bin/sh\n# `casrl fleet submit` ran this; run it again to resubmit "
                                           "(the learner resumes from its checkpoint)\nexec " + line + "\n");
  if (a.dry_run) {
    fmt::print("{}\n", line);
    return;
  }
  const CommandResult r = run_command(sbatch, 60);
  std::smatch m;
  const std::regex job_re(R"(^\s*([0-9]+)(;\S+)?\s*$)");
  std::string first_line = r.output.substr(0, r.output.find('\n'));
  if (r.exit_code != 0 || !std::regex_match(first_line, m, job_re)) {
    throw Error(fmt::format("sbatch failed (exit {}): {}", r.exit_code, r.output.empty() ? "no output" : r.output));
  }
  const std::string job = m[1];
  std::ofstream(run_dir / "jobs.txt", std::ios::app) << job << "\n";
  fmt::print("submitted job {}\nrun folder {}\nwatch: casrl fleet status {}\n", job, run_dir.string(), job);
}

struct StatusArgs {
  std::string job;
  std::string run_dir;
  double timeout_s = 10;
};

// "Key=Value Key2=Value ..." of `scontrol show job -o`.
std::string scontrol_field(const std::string& text, const std::string& key) {
  const std::regex re("(^|\\s)" + key + "=(\\S*)");
  std::smatch m;
  return std::regex_search(text, m, re) ? m[2].str() : std::string();
}

void run_status(const StatusArgs& a) {
  if (!std::regex_match(a.job, std::regex(R"([0-9]+(_[0-9]+)?)"))) throw UsageError("JOBID '" + a.job + "': not a Slurm job id");
  const CommandResult show = run_command({"scontrol", "show", "job", "-o", a.job}, 20);
  std::string state, work_dir = a.run_dir;
  if (show.exit_code == 0) {
    state = scontrol_field(show.output, "JobState");
    if (work_dir.empty()) work_dir = scontrol_field(show.output, "WorkDir");
    fmt::print("job {}: {} (reason {}) | elapsed {} of {} | nodes {} | restarts {} | exit code {}\n", a.job, state,
               scontrol_field(show.output, "Reason"), scontrol_field(show.output, "RunTime"),
               scontrol_field(show.output, "TimeLimit"), scontrol_field(show.output, "NodeList"),
               scontrol_field(show.output, "Restarts"), scontrol_field(show.output, "ExitCode"));
  } else {
    // Gone from the controller (MinJobAge): the accounting database, where there is one.
    const CommandResult acct =
        run_command({"sacct", "-n", "-P", "-j", a.job, "-o", "JobID,JobName,State,ExitCode,Elapsed,WorkDir"}, 20);
    if (acct.exit_code != 0 || acct.output.empty()) {
      throw InputError(fmt::format("job {}: not known to Slurm (scontrol: {}; sacct: {})", a.job,
                                   show.output.substr(0, show.output.find('\n')),
                                   acct.output.substr(0, acct.output.find('\n'))));
    }
    fmt::print("job {} (from sacct):\n{}", a.job, acct.output);
    std::istringstream first(acct.output);
    std::string row;
    std::getline(first, row);
    state = row.substr(0, row.find('|'));
    std::vector<std::string> cols;
    std::stringstream ss(row);
    for (std::string c; std::getline(ss, c, '|');) cols.push_back(c);
    if (cols.size() >= 6) {
      state = cols[2];
      if (work_dir.empty()) work_dir = cols[5];
    }
  }
  const CommandResult steps = run_command({"squeue", "-h", "-s", "-j", a.job, "-o", "%i|%j|%M|%N"}, 20);
  if (steps.exit_code == 0 && !steps.output.empty()) {
    fmt::print("steps:\n");
    std::istringstream in(steps.output);
    for (std::string l; std::getline(in, l);) {
      std::vector<std::string> c;
      std::stringstream ss(l);
      for (std::string x; std::getline(ss, x, '|');) c.push_back(x);
      if (c.size() == 4) fmt::print("  {:<14} {:<12} {:>10}  {}\n", c[0], c[1], c[2], c[3]);
    }
  }
  if (work_dir.empty()) return;
  const fs::path run(work_dir);
  fmt::print("run folder {}\n", run.string());
  // The fleet's restarts, as fleet.sbatch logged them.
  int restarts = 0, learner_restarts = 0;
  {
    std::ifstream out(run / ("slurm-" + a.job.substr(0, a.job.find('_')) + ".out"));
    for (std::string l; std::getline(out, l);) {
      if (l.find("restarted (restart") == std::string::npos) continue;
      (l.find("] learner: ") != std::string::npos ? learner_restarts : restarts) += 1;
    }
  }
  fmt::print("worker restarts in this job: {}\nlearner restarts in this job: {}\n", restarts, learner_restarts);
  if (state != "RUNNING") {
    fmt::print("no live view (the job is {}); checkpoint {}: {}\n", state.empty() ? "?" : state,
               (run / "checkpoint.ckpt").string(), fs::exists(run / "checkpoint.ckpt") ? "present" : "absent");
    return;
  }
  // The monitor's view, through the job's Discovery Server (fleet.sbatch wrote its address).
  const std::string disc = read_file(run / "discovery.env");
  const std::string server = scontrol_field(disc, "ROS_DISCOVERY_SERVER");
  const std::string domain = scontrol_field(disc, "CASRL_DOMAIN");
  if (server.empty() || domain.empty()) throw InputError((run / "discovery.env").string() + ": no discovery address");
  ::setenv("ROS_DISCOVERY_SERVER", server.c_str(), 1);  // read by Fast DDS when the participant is created
  // The job's QoS file, so this participant speaks the same transports as the fleet.
  if (const std::string qos = scontrol_field(disc, "CASRL_QOS_FILE"); !qos.empty() && fs::exists(qos)) {
    ::setenv("CASRL_QOS_FILE", qos.c_str(), 1);
  }
  std::atomic<bool>& stop = install_stop_handlers();
  TeardownDeadline teardown("casrl fleet status");
  transport::Participant participant({std::stoi(domain)}, "casrl-fleet-status");
  transport::FleetObserver observer(participant);
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] {
    fmt::print("fleet (DDS domain {}, discovery server {}):\n", domain, server);
    fmt::print("{}", transport::render_text(transport::settled_snapshot(observer, a.timeout_s, 3.0, &stop)));
  });
}

}  // namespace

void add_fleet_submit_commands(CLI::App& fleet) {
  auto a = std::make_shared<SubmitArgs>();
  CLI::App* sub = fleet.add_subcommand(
      "submit", "Submit a fleet as one batch job (Slurm): discovery server + learner on the first node, workers spread");
  sub->add_flag("--slurm", a->slurm, "Submit to Slurm with sbatch (deploy/slurm/fleet.sbatch)");
  sub->add_option("--nodes", a->nodes, "Nodes to allocate")->capture_default_str();
  sub->add_option("--workers", a->workers, "Rollout worker processes (one srun step each)")->capture_default_str();
  sub->add_option("--time", a->time, "Time limit (sbatch --time, e.g. 2:00:00)");
  sub->add_option("--partition", a->partition, "Partition (sbatch --partition)");
  using PO = transport::ProcessOptions;
  a->common.add(*sub, PO::kConfig | PO::kDomain | PO::kRunDir);
  sub->footer("The shared options are passed to every process; --config is copied to the run folder. --run-dir: on "
              "storage every node sees (default runs/slurm-<preset>-<UTC>); a reused run folder is resumed.");
  sub->add_option("--updates", a->updates, "Stop at this update count (default: the configuration's)");
  sub->add_option("--minutes", a->minutes, "Also stop after this wall time");
  sub->add_option("--discovery-port", a->discovery_port, "UDP port of the job's Discovery Server")->capture_default_str();
  sub->add_option("--learner-restarts", a->learner_restarts,
                  "Restarts of the learner inside the allocation (it resumes from the run folder's checkpoint)")
      ->capture_default_str();
  sub->add_option("--worker-restarts", a->worker_restarts, "Restarts per worker inside the allocation")
      ->capture_default_str();
  sub->add_flag("--share-cpus", a->share_cpus,
                "Let the processes share the allocation's CPUs (sbatch --overcommit, srun --overlap; small nodes)");
  sub->add_option("--qos", a->qos_file, "QoS XML that travels with the job (default $CASRL_QOS_FILE, else the built-in)");
  sub->add_flag("--dry-run", a->dry_run, "Write the run folder and print the sbatch command without submitting");
  sub->add_option("sbatch-options", a->sbatch_args, "Extra sbatch options, after --");
  sub->callback([a] { run_submit(*a); });

  auto s = std::make_shared<StatusArgs>();
  CLI::App* st = fleet.add_subcommand("status", "A submitted fleet: its Slurm job and steps, and the monitor's view");
  st->add_option("JOBID", s->job, "Slurm job id printed by fleet submit")->required();
  st->add_option("--run-dir", s->run_dir, "Run folder (default: the job's working directory)");
  st->add_option("--timeout", s->timeout_s, "Seconds to wait for the learner's stats")->capture_default_str();
  st->callback([s] { run_status(*s); });
}

}  // namespace casrl::cli
