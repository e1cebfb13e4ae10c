// `casrl monitor`: a live view of a fleet (learner throughput, lag, drops; every worker, lost ones marked),
// refreshed about once a second; `--prometheus PORT` serves the same numbers on 127.0.0.1 in Prometheus text.
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include "commands.h"
#include "core/error.h"
#include "core/signals.h"
#include "core/teardown_deadline.h"
#include "metrics/metrics_server.h"
#include "transport/dds.h"
#include "transport/codec.h"
#include "transport/fleet_metrics.h"
#include "transport/monitor.h"
#include "transport/process_options.h"

namespace casrl::cli {

namespace {

struct MonitorArgs {
  transport::ProcessOptions common;  // --domain, --secure
  int prometheus_port = 0;
  double duration_s = 0;
  bool once = false;
  double lost_after_s = 3.0;
  double refresh_s = 1.0;
};

void run_monitor(const MonitorArgs& a) {
  if (a.prometheus_port < 0 || a.prometheus_port > 65535) {
    throw UsageError(fmt::format("--prometheus {}: PORT must be in [1, 65535]", a.prometheus_port));
  }
  const int domain = a.common.resolved_domain();
  a.common.secure.apply("monitor");
  std::atomic<bool>& stop = install_stop_handlers();
  TeardownDeadline teardown("casrl monitor");
  transport::Participant participant({domain}, "casrl-monitor");
  transport::FleetObserver observer(participant, a.lost_after_s);
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] {
    std::unique_ptr<metrics::MetricsServer> server;  // stopped and joined when the work ends
    if (a.prometheus_port > 0) {
      server = std::make_unique<metrics::MetricsServer>(metrics::Endpoint{"127.0.0.1", a.prometheus_port},
                                                        [&observer](metrics::Exposition& e) {
                                                          transport::describe_fleet(observer.snapshot(), e);
                                                        },
                                                        "--prometheus");
    }
    const auto t0 = std::chrono::steady_clock::now();
    auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
    if (a.once) {
      // Up to 10 s for the learner's stats, then up to 3 s for the heartbeat of every worker it reports live.
      const transport::FleetSnapshot snap = transport::settled_snapshot(observer, 10.0, 3.0, &stop);
      if (!snap.learner && snap.workers.empty() && snap.servers.empty()) {
        // Nothing heard: no fleet here, or one this monitor may not read (a secured fleet without --secure, or
        // the wrong credentials: DDS-Security reports that only as "no match").
        throw Error(fmt::format("no fleet seen on DDS domain {} within 10 s (no learner stats, no worker or policy-server heartbeats){}",
                                domain, a.common.secure.enabled() ? "" : "; a secured fleet is invisible without --secure DIR"));
      }
      print_stdout(transport::render_text(snap));
    } else {
      const bool tty = isatty(STDOUT_FILENO) != 0;
      while (!stop.load() && (a.duration_s <= 0 || elapsed() < a.duration_s)) {
        const std::string view = transport::render_text(observer.snapshot());
        if (tty) {
          print_stdout(fmt::format("\033[H\033[2Jcasrl monitor (DDS domain {}) - Ctrl-C to quit\n\n{}", domain, view));
        } else {
          print_stdout(fmt::format("--- {:.0f} s\n{}", elapsed(), view));
        }
        const auto next = std::chrono::steady_clock::now() + std::chrono::duration<double>(a.refresh_s);
        while (!stop.load() && std::chrono::steady_clock::now() < next) {
          std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
      }
    }
  });
}

struct ScenarioArgs {
  std::uint32_t worker = 0;
  bool all = false;
  std::string family;
  std::string agents;
  std::string mix;
  std::int64_t seed = -1;
  transport::ProcessOptions common;  // --domain, --secure
  double timeout_s = 30;
};

void run_scenario_set(const ScenarioArgs& a) {
  wire::ScenarioCommand cmd;
  if (a.all == (a.worker != 0)) throw UsageError("give exactly one of --worker ID and --all");
  cmd.worker_id(a.all ? 0xFFFFFFFFU : a.worker);
  cmd.family(a.family);
  if (!a.agents.empty()) {
    int lo = 0, hi = 0;
    char dash = 0;
    std::string rest;
    if (std::sscanf(a.agents.c_str(), "%d%c%d", &lo, &dash, &hi) == 3 && dash == '-') {
    } else if (std::sscanf(a.agents.c_str(), "%d", &lo) == 1 && a.agents.find('-') == std::string::npos) {
      hi = lo;
    } else {
      throw UsageError("--agents '" + a.agents + "': expected MIN-MAX (e.g. 2-4) or N");
    }
    cmd.min_agents(lo);
    cmd.max_agents(hi);
  }
  if (!a.mix.empty()) {
    double n = 0, l = 0, s = 0;
    char c1 = 0, c2 = 0;
    if (std::sscanf(a.mix.c_str(), "%lf%c%lf%c%lf", &n, &c1, &l, &c2, &s) != 5 || c1 != ',' || c2 != ',') {
      throw UsageError("--mix '" + a.mix + "': expected NONCOOP,LEARNING,STATIC shares (e.g. 0.1,0.8,0.1)");
    }
    cmd.set_mix(true);
    cmd.mix_noncooperative(n);
    cmd.mix_learning(l);
    cmd.mix_static(s);
  }
  if (a.seed >= 0) {
    cmd.set_seed(true);
    cmd.seed(static_cast<std::uint64_t>(a.seed));
  }
  if (cmd.family().empty() && cmd.min_agents() == 0 && !cmd.set_mix() && !cmd.set_seed()) {
    throw UsageError("nothing to change: give --family, --agents, --mix and/or --seed");
  }
  if (const std::string err = transport::check_command(cmd); !err.empty()) throw UsageError(err);
  // Unique and increasing across senders: the wall clock in microseconds.
  cmd.command_id(static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count()));

  const int domain = a.common.resolved_domain();
  a.common.secure.apply("scenario-cli");
  std::atomic<bool>& stop = install_stop_handlers();
  TeardownDeadline teardown("casrl scenario");
  transport::Participant participant({domain}, "casrl-scenario");
  transport::FleetObserver observer(participant);
  transport::Writer<wire::ScenarioCommand> writer(participant, transport::Topic::kScenarioCommands);
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] {
    // The target must be known (heartbeat) and matched before the command is sent (commands are not kept).
    // --all: the learner's list of live workers is the fleet (heartbeats arrive one by one); without a learner,
    // the workers heard from in the first 2 s.
    const auto t_start = std::chrono::steady_clock::now();
    auto targets_known = [&] {
      const auto s = observer.snapshot();
      if (a.all) {
        std::size_t want = 0;
        if (s.learner) {
          for (std::uint32_t id : s.learner->live_workers()) {
            if (s.workers.count(id) == 0) return false;
          }
          want = s.learner->live_workers().size();
        } else if (std::chrono::steady_clock::now() - t_start < std::chrono::seconds(2)) {
          return false;
        }
        want = std::max(want, s.workers.size());
        return want > 0 && writer.matched() >= static_cast<int>(want);
      }
      auto it = s.workers.find(a.worker);
      return it != s.workers.end() && !it->second.lost && writer.matched() >= 1;
    };
    if (!transport::wait_until(targets_known, a.timeout_s, &stop)) {
      std::string known;
      for (const auto& [id, w] : observer.snapshot().workers) known += fmt::format(" {}{}", id, w.lost ? "(lost)" : "");
      throw Error(fmt::format("worker {} not found on DDS domain {} within {:.0f} s (workers seen:{})",
                              a.all ? std::string("*") : std::to_string(a.worker), domain, a.timeout_s,
                              known.empty() ? " none" : known));
    }
    auto applied = [&] {
      const auto s = observer.snapshot();
      for (const auto& [id, w] : s.workers) {
        if ((a.all || id == a.worker) && !w.lost && w.status.last_command_id() < cmd.command_id()) return false;
      }
      return true;
    };
    // Resent (same id; workers apply an id once) until every target reports it applied: a reader that matched
    // this writer later than the writer matched it can miss a volatile sample.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(a.timeout_s);
    bool done = false;
    while (!done && !stop.load() && std::chrono::steady_clock::now() < deadline) {
      if (!writer.write(cmd)) spdlog::warn("the scenario command was not accepted by DDS; retrying");
      writer.wait_acked(1.0);
      done = transport::wait_until(applied, 1.0, &stop);
    }
    if (!done) {
      throw Error(fmt::format("the scenario command was not reported applied within {:.0f} s (see the worker's log)",
                              a.timeout_s));
    }
    std::string refused;
    for (const auto& [id, w] : observer.snapshot().workers) {
      if (!(a.all || id == a.worker) || w.lost) continue;
      if (w.status.last_command_id() == cmd.command_id() && !w.status.last_command_error().empty()) {
        refused += fmt::format(" worker {}: {};", id, w.status.last_command_error());
      } else {
        print_stdout(fmt::format("worker {}: {} (command {})\n", id, w.status.scenario_id(), cmd.command_id()));
      }
    }
    if (!refused.empty()) throw InputError("the scenario command was refused:" + refused);
  });
}

}  // namespace

void add_monitor_command(CLI::App& app) {
  auto args = std::make_shared<MonitorArgs>();
  CLI::App* sub = app.add_subcommand("monitor", "Live view of a training fleet over DDS");
  sub->add_option("--prometheus", args->prometheus_port, "Also serve the numbers at http://127.0.0.1:PORT/metrics");
  sub->add_option("--duration", args->duration_s, "Quit after this many seconds (0: until Ctrl-C)");
  sub->add_option("--lost-after", args->lost_after_s, "Seconds of silence before a process is shown as lost")
      ->capture_default_str();
  sub->add_flag("--once", args->once, "Print one view (after the learner's stats arrive) and quit");
  args->common.add(*sub, transport::ProcessOptions::kDomain | transport::ProcessOptions::kSecure);
  sub->callback([args] { run_monitor(*args); });
}

void add_scenario_command(CLI::App& app) {
  CLI::App* sc = app.add_subcommand("scenario", "Change what running workers simulate");
  sc->require_subcommand(1);
  auto args = std::make_shared<ScenarioArgs>();
  CLI::App* set = sc->add_subcommand("set", "Send a scenario command; waits until the worker reports it applied");
  set->add_option("--worker", args->worker, "Worker id");
  set->add_flag("--all", args->all, "Every worker");
  set->add_option("--family", args->family, "mixed | random | circle | swap");
  set->add_option("--agents", args->agents, "Agent count range MIN-MAX (or N); stops following the curriculum");
  set->add_option("--mix", args->mix, "Policy mix NONCOOP,LEARNING,STATIC (shares)");
  set->add_option("--seed", args->seed, "New run seed for the worker's scenario and action streams");
  set->add_option("--timeout", args->timeout_s, "Seconds to wait for the worker")->capture_default_str();
  args->common.add(*set, transport::ProcessOptions::kDomain | transport::ProcessOptions::kSecure);
  set->callback([args] { run_scenario_set(*args); });
}

}  // namespace casrl::cli
