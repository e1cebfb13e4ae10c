// `casrl fleet up`: one learner and K workers on this machine (child processes, logs in the run folder), gated on
// DDS matching, one progress view, Ctrl-C forwarded (learner checkpoints, workers flush), everything reaped.
#include <fmt/format.h>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <csignal>
#include <ctime>
#include <thread>

#include "commands.h"
#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/progress.h"
#include "core/signals.h"
#include "core/subprocess.h"
#include "core/teardown_deadline.h"
#include "transport/dds.h"
#include "transport/monitor.h"
#include "transport/process_options.h"

namespace casrl::cli {

namespace {

using Clock = std::chrono::steady_clock;

struct FleetArgs {
  int workers = 2;
  transport::ProcessOptions common;  // --preset/--config/--set, --domain, --run-dir, --secure
  std::int64_t updates = -1;
  double minutes = 0;
  int max_policy_lag = 4;
  int prefetch = 0;
  double discovery_timeout_s = 60;
  bool restart_learner = false;  // restart a learner that ended abnormally (it resumes from its checkpoint)
  int max_restarts = 10;         // restart budget per process (0: never restart)
  double worker_timeout_s = -1;  // > 0: the learner's --worker-timeout
  std::string worker_netns;      // "NAME{}": worker i runs in network namespace NAME<i> (`ip netns exec`)
};

// A fleet process under supervision: restarted after an abnormal end (a signal or a non-zero exit) with an
// exponential backoff (1 s, 2 s, 4 s ... at most 30 s) while its restart budget lasts; every start, end and restart
// logged (fleet.log) and counted. A normal exit (0) is final.
class Supervised {
 public:
  Supervised(std::string name, std::vector<std::string> args, std::filesystem::path log, int budget)
      : name_(std::move(name)), args_(std::move(args)), log_(std::move(log)), budget_(budget) {
    start();
  }
  const std::string& name() const { return name_; }
  Subprocess& proc() { return *proc_; }
  bool running() { return proc_->running(); }
  int restarts() const { return restarts_; }
  bool given_up() const { return given_up_; }
  bool pending() const { return pending_; }  // ended abnormally, restart scheduled
  // Checks the child; when it ended abnormally, schedules (or, once the backoff passed, performs) a restart while
  // `restart` allows and the budget lasts. Returns true while the process is running or will be restarted.
  bool supervise(bool restart) {
    if (proc_->running()) return true;
    if (!pending_) {
      if (given_up_ || ended_reported_) return false;
      const int st = proc_->status().value_or(0);
      ended_reported_ = true;
      if (exited_ok(st)) {
        spdlog::info("fleet: {} ended ({})", name_, describe_status(st));
        return false;
      }
      if (!restart || restarts_ >= budget_) {
        given_up_ = restart;
        spdlog::warn("fleet: {} ended ({}){}; see {}", name_, describe_status(st),
                     restart ? fmt::format(", restart budget of {} used up", budget_) : std::string(),
                     log_.string());
        return false;
      }
      backoff_s_ = std::min(30.0, restarts_ == 0 ? 1.0 : 2 * backoff_s_);
      due_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(backoff_s_));
      pending_ = true;
      spdlog::warn("fleet: {} ended ({}); restart {} of {} in {:.0f} s", name_, describe_status(st), restarts_ + 1,
                   budget_, backoff_s_);
    }
    if (Clock::now() < due_) return true;
    pending_ = false;
    ended_reported_ = false;
    ++restarts_;
    start();
    return true;
  }

 private:
  void start() {
    // The process reports how often it was restarted (learner stats, worker heartbeat; `casrl monitor` shows it).
    std::vector<std::string> args = args_;
    args.insert(args.end(), {"--restarts", std::to_string(restarts_)});
    proc_ = std::make_unique<Subprocess>(args, log_);
    spdlog::info("fleet: started {} (pid {})", name_, proc_->pid());
  }
  std::string name_;
  std::vector<std::string> args_;
  std::filesystem::path log_;
  int budget_;
  std::unique_ptr<Subprocess> proc_;
  int restarts_ = 0;
  bool pending_ = false, given_up_ = false, ended_reported_ = false;
  double backoff_s_ = 0;
  Clock::time_point due_{};
};

void run_fleet(const FleetArgs& a) {
  if (a.workers < 1 || a.workers > 64) throw UsageError("--workers must be in [1, 64]");
  // Validate the configuration here, so a typo fails before any process starts.
  const config::TrainConfig cfg = a.common.compose();
  const int domain = a.common.resolved_domain();
  const std::filesystem::path run_dir =
      a.common.run_dir.empty() ? "runs/fleet-" + a.common.preset + "-" + utc_stamp() : a.common.run_dir;
  ensure_writable_dir(run_dir);
  // The fleet's own messages also go to the run folder: its terminal may vanish (SIGHUP) or its stdout be a closed
  // pipe or a full disk, and the record of what happened must survive that.
  spdlog::default_logger()->sinks().push_back(
      std::make_shared<spdlog::sinks::basic_file_sink_mt>((run_dir / "fleet.log").string()));
  spdlog::default_logger()->flush_on(spdlog::level::info);
  const std::string learner_exe = find_sibling_exe("casrl-learner");
  const std::string worker_exe = find_sibling_exe("casrl-worker");
  std::vector<std::string> common = a.common.config_args();
  common.insert(common.end(), {"--domain", std::to_string(domain), "--no-progress"});
  if (a.common.secure.enabled()) common.insert(common.end(), {"--secure", a.common.secure.absolute_dir()});
  a.common.secure.apply("monitor");  // this launcher only observes

  std::atomic<bool>& stop = install_stop_handlers();
  TeardownDeadline teardown("casrl fleet");
  transport::Participant participant({domain}, "casrl-fleet");
  transport::FleetObserver observer(participant);
  TeardownArm arm_teardown(teardown);  // armed after the processes below are stopped, before the DDS entities go
  report_errors_now([&] {
    std::vector<std::string> largs = {learner_exe, "--run-dir", run_dir.string(), "--max-policy-lag",
                                      std::to_string(a.max_policy_lag), "--prefetch", std::to_string(a.prefetch)};
    largs.insert(largs.end(), common.begin(), common.end());
    if (a.updates >= 0) largs.insert(largs.end(), {"--updates", std::to_string(a.updates)});
    if (a.worker_timeout_s > 0) largs.insert(largs.end(), {"--worker-timeout", fmt::format("{}", a.worker_timeout_s)});
    if (a.minutes > 0) largs.insert(largs.end(), {"--minutes", fmt::format("{}", a.minutes)});
    const auto t0 = Clock::now();
    if (a.max_restarts < 0) throw UsageError("--max-restarts must be >= 0");
    if (!a.worker_netns.empty() && a.worker_netns.find("{}") == std::string::npos) {
      throw UsageError("--worker-netns needs a {} where the worker id goes (e.g. host-{})");
    }
    const std::string ip_exe = a.worker_netns.empty() ? std::string() : find_system_exe("ip");
    if (!a.worker_netns.empty() && ip_exe.empty()) throw Error("--worker-netns: no `ip` (iproute2) on this machine");
    Supervised learner_sv("learner", largs, run_dir / "learner.log", a.max_restarts);
    Subprocess& learner0 = learner_sv.proc();
    std::vector<std::unique_ptr<Supervised>> workers;
    // The configuration's environments are shared out (worker i gets its part), so K workers together step as
    // many scenarios as `casrl train` does, and segments span as many policy versions.
    const std::vector<int> shares = worker_env_shares(cfg.ppo().num_envs(), a.workers);
    for (int i = 1; i <= a.workers; ++i) {
      const int mine = shares[static_cast<std::size_t>(i - 1)];
      std::vector<std::string> wargs = {worker_exe, "--id", std::to_string(i), "--envs", std::to_string(mine)};
      wargs.insert(wargs.end(), common.begin(), common.end());
      if (!a.worker_netns.empty()) {  // `ip netns exec` execs the worker: the pid stays the worker's
        wargs.insert(wargs.begin(), {ip_exe, "netns", "exec", fmt::format(fmt::runtime(a.worker_netns), i)});
      }
      workers.push_back(std::make_unique<Supervised>(fmt::format("worker {}", i), wargs,
                                                     run_dir / fmt::format("worker-{}.log", i), a.max_restarts));
    }
    spdlog::info("fleet: learner (pid {}) and {} workers on DDS domain {}; logs and checkpoint in {}", learner0.pid(),
                 a.workers, domain, run_dir.string());

    // Gate on DDS matching (the learner sees every worker's trajectory writer; every worker holds weights), never on
    // sleeps.
    const bool up = transport::wait_until(
        [&] {
          if (!learner_sv.running()) return true;
          const transport::FleetSnapshot s = observer.snapshot();
          if (!s.learner || static_cast<int>(s.learner->matched_workers()) < a.workers) return false;
          int running = 0;
          for (const auto& [id, w] : s.workers) running += (!w.lost && w.status.policy_version() >= 0) ? 1 : 0;
          return running >= a.workers;
        },
        a.discovery_timeout_s, &stop);
    if (!learner_sv.running() && !exited_ok(learner_sv.proc().status().value_or(1))) {
      throw Error("the learner exited during start-up (" + describe_status(learner_sv.proc().status().value_or(0)) +
                  "); see " + (run_dir / "learner.log").string());
    }
    if (up && learner_sv.running()) {
      spdlog::info("fleet up: learner matched {} workers in {:.1f} s", a.workers,
                   std::chrono::duration<double>(Clock::now() - t0).count());
    } else if (!stop.load()) {
      spdlog::warn("fleet: not every worker matched within {:.0f} s; continuing (see `casrl monitor`)",
                   a.discovery_timeout_s);
    }

    const std::int64_t target = a.updates >= 0 ? a.updates : cfg.updates();
    Progress progress("fleet", target > 0 ? target : 0, "updates");
    std::int64_t shown = -1, first_update = -1;
    while (!stop.load() && learner_sv.supervise(a.restart_learner)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      for (auto& w : workers) w->supervise(true);
      const transport::FleetSnapshot s = observer.snapshot();
      if (!s.learner) continue;
      const wire::LearnerStats& l = *s.learner;
      if (first_update < 0) {
        first_update = l.update();
        shown = l.update();
      }
      int live = 0, restarts = learner_sv.restarts();
      for (const auto& w : workers) restarts += w->restarts();
      std::int64_t vmin = -1;
      for (const auto& [id, w] : s.workers) {
        if (w.lost) continue;
        ++live;
        vmin = vmin < 0 ? w.status.policy_version() : std::min(vmin, w.status.policy_version());
      }
      const std::int64_t done = std::max<std::int64_t>(0, l.update() - shown);
      shown = l.update();
      progress.tick(done, fmt::format("update {} | {:.0f} samples/s | update {:.2f} s | lag {:.2f} | queue {} | "
                                      "workers {}/{} (oldest v{}) | dropped stale {} overflow {} | restarts {}",
                                      l.update(), l.samples_per_s(), l.update_s(), l.lag_mean(), l.queue_depth(), live,
                                      a.workers, vmin, l.dropped_stale(), l.dropped_overflow(), restarts));
    }
    if (stop.load()) spdlog::info("fleet: stopping (signal {}); the learner writes its checkpoint", stop_signal());
    // Learner first (it checkpoints on SIGTERM), then the workers.
    Subprocess& learner = learner_sv.proc();
    const int ls = learner.running() ? learner.stop(120.0) : learner.status().value_or(0);
    for (auto& w : workers) w->proc().stop(10.0);
    std::string counts = fmt::format("learner {}", learner_sv.restarts());
    for (const auto& w : workers) counts += fmt::format(", {} {}", w->name(), w->restarts());
    spdlog::info("fleet: restarts: {}", counts);
    progress.finish(fmt::format("learner {}", describe_status(ls)));
    const transport::FleetSnapshot s = observer.snapshot();
    const std::string down = fmt::format("fleet down: learner {}; update {}; checkpoint {}", describe_status(ls),
                                         s.learner ? s.learner->update() : -1, (run_dir / "checkpoint.ckpt").string());
    if (!print_stdout(down + "\n")) spdlog::info("{}", down);  // stdout gone: the line still reaches fleet.log
    if (!exited_ok(ls) && !stop.load()) {
      throw Error("the learner ended with " + describe_status(ls) + "; see " + (run_dir / "learner.log").string());
    }
  });
}

}  // namespace

void add_fleet_command(CLI::App& app) {
  CLI::App* fleet = app.add_subcommand("fleet", "Run a distributed training fleet (learner + workers over DDS)");
  fleet->require_subcommand(1);
  auto args = std::make_shared<FleetArgs>();
  CLI::App* up = fleet->add_subcommand("up", "Start one learner and K workers on this machine until done or Ctrl-C");
  up->add_option("--workers", args->workers, "Rollout worker processes")->capture_default_str();
  using PO = transport::ProcessOptions;
  args->common.add(*up, PO::kConfig | PO::kDomain | PO::kRunDir | PO::kSecure);
  up->footer("The shared options are passed to every process. --run-dir default: runs/fleet-<preset>-<UTC>; it holds "
             "the learner's checkpoint and logs and every process's log.");
  up->add_option("--updates", args->updates, "Stop at this update count (default: the configuration's)");
  up->add_option("--minutes", args->minutes, "Also stop after this wall time");
  up->add_option("--max-policy-lag", args->max_policy_lag, "Learner drops transitions older than this many versions")
      ->capture_default_str();
  up->add_option("--prefetch", args->prefetch,
                 "Extra quotas workers collect while an update runs (0: on-policy like casrl train)")
      ->capture_default_str();
  up->add_option("--discovery-timeout", args->discovery_timeout_s, "Seconds to wait for every worker to match")
      ->capture_default_str();
  up->add_flag("--restart-learner", args->restart_learner,
               "Restart a learner that ends abnormally (it resumes from the run folder's checkpoint)");
  up->add_option("--max-restarts", args->max_restarts,
                 "Restart budget per process (workers always, the learner with --restart-learner; backoff 1-30 s)")
      ->capture_default_str();
  up->add_option("--worker-timeout", args->worker_timeout_s,
                 "Seconds without a heartbeat before the learner declares a worker lost (default: the learner's)");
  up->add_option("--worker-netns", args->worker_netns,
                 "Run worker i in network namespace PATTERN with {} replaced by i (`ip netns exec`; needs root)");
  up->callback([args] { run_fleet(*args); });
}

}  // namespace casrl::cli
