// `casrl health`: exits 0 when the learner (or a worker) is heard from over DDS within --max-age seconds, 1 when its
// heartbeat is stale or absent (Kubernetes liveness probes, scripts). Learner stats (~1/s) and worker heartbeats
// (every 0.5 s) are volatile, best-effort samples: anything received was sent after this command joined, so one
// arrival proves the process's publishing thread is alive now.
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>

#include "commands.h"
#include "core/error.h"
#include "core/signals.h"
#include "core/teardown_deadline.h"
#include "transport/dds.h"
#include "transport/monitor.h"

namespace casrl::cli {

namespace {

struct HealthArgs {
  std::string role = "learner";
  std::int64_t id = -1;
  std::string host;
  int domain = -1;
  double max_age_s = 10;
};

std::string this_host() {
  char buf[256] = {};
  return gethostname(buf, sizeof buf - 1) == 0 ? std::string(buf) : std::string();
}

// Prints the healthy line; throws Error (exit 1) when stale or absent.
void run_health(const HealthArgs& a) {
  if (a.role != "learner" && a.role != "worker") throw UsageError("--role must be learner or worker");
  if (a.role == "learner" && (a.id >= 0 || !a.host.empty())) throw UsageError("--id/--host select a worker (--role worker)");
  if (a.max_age_s <= 0) throw UsageError("--max-age must be > 0");
  const std::string host = a.host == "self" ? this_host() : a.host;
  const int domain = transport::resolve_domain(a.domain);
  std::atomic<bool>& stop = install_stop_handlers();
  TeardownDeadline teardown("casrl health");
  transport::Participant participant({domain}, "casrl-health");
  // Anything older than max-age counts as silent; the observer only holds what arrived after it was created.
  transport::FleetObserver observer(participant, a.max_age_s);
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] {
    const auto t0 = std::chrono::steady_clock::now();
    auto matches = [&](const transport::WorkerView& w) {
      return (a.id < 0 || w.status.worker_id() == static_cast<std::uint32_t>(a.id)) &&
             (host.empty() || w.status.host() == host);
    };
    std::string what;
    if (a.role == "learner") {
      what = "the learner";
    } else {
      what = "worker";
      if (a.id >= 0) what += fmt::format(" {}", a.id);
      if (!host.empty()) what += fmt::format(" on host {}", host);
      if (a.id < 0 && host.empty()) what = "any worker";
    }
    std::string found;
    const bool ok = transport::wait_until(
        [&] {
          const transport::FleetSnapshot s = observer.snapshot();
          if (a.role == "learner") {
            if (!s.learner) return false;
            found = fmt::format("learner {} at update {} (session {:x})", s.learner->state(), s.learner->update(),
                                s.learner->learner_session());
            return true;
          }
          for (const auto& [id, w] : s.workers) {
            if (!matches(w)) continue;
            found = fmt::format("worker {} {} at policy v{} (pid {} on {})", id, w.status.state(),
                                w.status.policy_version(), w.status.pid(), w.status.host());
            return true;
          }
          return false;
        },
        a.max_age_s, &stop);
    const double waited_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (ok) {
      fmt::print("healthy: {} (heard after {:.1f} s on DDS domain {})\n", found, waited_s, domain);
      return;
    }
    throw Error(fmt::format("unhealthy: no heartbeat from {} within {:.1f} s on DDS domain {}", what, a.max_age_s, domain));
  });
}

}  // namespace

void add_health_command(CLI::App& app) {
  auto a = std::make_shared<HealthArgs>();
  CLI::App* sub = app.add_subcommand(
      "health", "Exit 0 if a fleet process is heard from over DDS within --max-age s, else 1 (liveness probes)");
  sub->add_option("--role", a->role, "learner | worker")->capture_default_str();
  sub->add_option("--id", a->id, "Worker id (--role worker; default: any)");
  sub->add_option("--host", a->host, "Only a worker on this host name ('self': this machine / pod)");
  sub->add_option("--domain", a->domain, "DDS domain (default $CASRL_DOMAIN, else 0)");
  sub->add_option("--max-age", a->max_age_s, "Seconds a heartbeat may be missing before the process counts as stale")
      ->capture_default_str();
  sub->callback([a] { run_health(*a); });
}

}  // namespace casrl::cli
