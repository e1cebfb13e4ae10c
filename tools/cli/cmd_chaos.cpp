// `casrl chaos --minutes M --workers K [--seed S]`: a chaos soak. Trains a local fleet (`casrl fleet up
// --restart-learner`, its own process group) while a seeded schedule SIGKILLs workers, SIGSTOPs and later SIGCONTs
// workers, and SIGKILLs the learner; the fleet's supervisor restarts what died. At the end it stops the fleet
// (SIGINT) and checks and prints the invariants: every checkpoint read after a kill loads (checksum intact) and
// never goes back; every learner restart resumed from exactly the checkpoint left by the kill; the learner's update
// never went back beyond that checkpoint; no transition was accepted from a worker session after the learner
// declared it lost, and every SIGSTOPped worker whose session was declared lost re-registered with a new session
// once SIGCONTed; the final checkpoint loads; no process of the fleet is left. Exit 1 when an invariant fails.
// With --netns the fleet runs on test hosts in network namespaces (NetnsHosts: learner, Discovery Server and this
// observer on one host, one worker per other host) and the schedule also cuts a worker host's link for 0.5-5.5 s
// (`ip link set eth0 down`, then up): a cut longer than the learner's --worker-timeout must close the worker's
// session, and the worker must re-register once the link is back. Exit 77 when namespaces cannot be created.
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <thread>

#include "commands.h"
#include "config/checkpoint.h"
#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/signals.h"
#include "core/subprocess.h"
#include "core/teardown_deadline.h"
#include "netns_hosts.h"
#include "transport/dds.h"
#include "transport/monitor.h"

namespace casrl::cli {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct ChaosArgs {
  double minutes = 2;
  int workers = 3;
  std::uint64_t seed = 1;
  std::string preset = "tiny";
  std::string run_dir;
  int domain = -1;
  double fault_every_s = 6;  // mean time between faults
  bool netns = false;        // hosts in network namespaces; link cuts join the schedule
  double worker_timeout_s = 3;  // the learner's --worker-timeout
};

// The Fast DDS Discovery Server on the learner host (multicast does not cross NetnsHosts' bridge).
std::vector<std::string> discovery_server_argv(const std::string& ip, int port) {
  if (const std::string ds = find_system_exe("fast-discovery-server"); !ds.empty()) {
    return {ds, "-i", "0", "-l", ip, "-p", std::to_string(port)};
  }
  if (const std::string fd = find_system_exe("fastdds"); !fd.empty()) {
    return {fd, "discovery", "-i", "0", "-l", ip, "-p", std::to_string(port)};
  }
  throw NetnsUnavailable("no Fast DDS discovery server (install fastdds-tools)");
}

std::string slurp(const fs::path& p) {
  std::stringstream ss;
  ss << std::ifstream(p, std::ios::binary).rdbuf();
  return ss.str();
}

int last_started_pid(const std::string& log, const std::string& name) {
  const std::string key = "fleet: started " + name + " (pid ";
  const auto at = log.rfind(key);
  return at == std::string::npos ? -1 : std::stoi(log.substr(at + key.size()));
}

// Every pid of a "fleet: started ... (pid N)" line.
std::vector<int> started_pids(const std::string& log) {
  std::vector<int> out;
  const std::string key = "(pid ";
  for (std::size_t at = log.find("fleet: started "); at != std::string::npos; at = log.find("fleet: started ", at + 1)) {
    const auto k = log.find(key, at);
    if (k != std::string::npos) out.push_back(std::stoi(log.substr(k + key.size())));
  }
  return out;
}

// Every "resumed from ... at update N" of a learner.log, in order.
std::vector<std::int64_t> resumed_updates(const std::string& log) {
  std::vector<std::int64_t> out;
  const std::string key = " at update ";
  for (std::size_t at = log.find("resumed from "); at != std::string::npos; at = log.find("resumed from ", at + 1)) {
    const auto k = log.find(key, at);
    if (k != std::string::npos) out.push_back(std::stoll(log.substr(k + key.size())));
  }
  return out;
}

void run_chaos(const ChaosArgs& a) {
  if (a.workers < 1 || a.workers > 16) throw UsageError("--workers must be in [1, 16]");
  if (a.minutes <= 0) throw UsageError("--minutes must be > 0");
  if (a.worker_timeout_s <= 0) throw UsageError("--worker-timeout must be > 0");
  const int domain = transport::resolve_domain(a.domain);
  const fs::path run = a.run_dir.empty() ? fs::temp_directory_path() / fmt::format("casrl-chaos-{}", ::getpid())
                                         : fs::path(a.run_dir);
  ensure_writable_dir(run);
  std::atomic<bool>& stop = install_stop_handlers();
  const std::string self = find_sibling_exe("casrl");
  // --netns: the hosts, then this thread moves onto the learner host, so the Discovery Server, `fleet up` (and
  // through it the learner) and this observer all start there; `fleet up` starts each worker on its own host.
  std::unique_ptr<NetnsHosts> hosts;
  std::unique_ptr<Subprocess> discovery;
  constexpr int kDiscoveryPort = 11811;
  if (a.netns) {
    (void)discovery_server_argv("0.0.0.0", kDiscoveryPort);  // no server binary: skip before making namespaces
    hosts = std::make_unique<NetnsHosts>(a.workers, run / "netns.log");
    hosts->enter_learner_host();
    std::vector<std::string> argv = discovery_server_argv(hosts->learner_ip(), kDiscoveryPort);
    discovery = std::make_unique<Subprocess>(argv, run / "discovery.log");
    const std::string ds = fmt::format("{}:{}", hosts->learner_ip(), kDiscoveryPort);
    ::setenv("ROS_DISCOVERY_SERVER", ds.c_str(), 1);  // every participant from here on is a client of it
    // The server listens before its first client: wait for its UDP socket (ss inside this namespace).
    const bool listening = transport::wait_until(
        [&] {
          std::ifstream udp("/proc/net/udp");
          std::string line;
          const std::string port_hex = fmt::format(":{:04X} ", kDiscoveryPort);
          while (std::getline(udp, line)) {
            if (line.find(port_hex) != std::string::npos) return true;
          }
          return !discovery->running();
        },
        10);
    if (!listening || !discovery->running()) {
      throw Error("chaos: the discovery server did not start; see " + (run / "discovery.log").string());
    }
    spdlog::info("chaos: discovery server on {} (learner host {})", ds, hosts->learner_ns());
  }
  SpawnOptions spawn;
  spawn.new_process_group = true;
  std::vector<std::string> fleet_argv = {self, "fleet", "up", "--workers", std::to_string(a.workers), "--preset",
                                         a.preset, "--updates", "1000000", "--run-dir", run.string(), "--domain",
                                         std::to_string(domain), "--restart-learner", "--max-restarts", "1000",
                                         "--worker-timeout", fmt::format("{}", a.worker_timeout_s), "--set",
                                         "checkpoint_every=2"};
  if (hosts) fleet_argv.insert(fleet_argv.end(), {"--worker-netns", hosts->worker_ns_pattern()});
  Subprocess fleet(fleet_argv, run / "fleet-stdout.log", spawn);
  TeardownDeadline teardown("casrl chaos");
  transport::Participant participant({domain}, "casrl-chaos");
  transport::FleetObserver observer(participant, 3.0);
  TeardownArm arm_teardown(teardown);
  report_errors_now([&] {
    const fs::path ckpt = run / "checkpoint.ckpt";
    const fs::path flog = run / "fleet.log";
    auto trains = [&] {
      const auto s = observer.snapshot();
      return s.learner && s.learner->update() >= 2;
    };
    if (!transport::wait_until(trains, 90, &stop)) {
      throw Error("chaos: the fleet did not train within 90 s; see " + flog.string());
    }
    spdlog::info("chaos: fleet trains in {} (DDS domain {}{}); faults for {:.1f} min, seed {}", run.string(), domain,
                 hosts ? ", hosts in network namespaces" : "", a.minutes, a.seed);

    std::mt19937_64 rng(a.seed);
    std::vector<std::string> failures;
    std::vector<std::int64_t> kill_checkpoints;  // checkpoint update read after each learner kill
    int worker_kills = 0, worker_stops = 0, learner_kills = 0, link_cuts = 0;
    std::int64_t updates_lost = 0, max_update = -1;
    std::uint64_t session = 0, session_at_kill = 0;
    std::int64_t floor = 0;  // the update the current learner session may not go below
    std::int64_t session_update = -1;
    std::map<int, Clock::time_point> stopped;  // SIGSTOPped pid -> when to SIGCONT
    std::map<int, Clock::time_point> cut;      // worker whose link is down -> when to bring it up
    std::map<int, int> cut_pid;                // worker whose link is down -> its pid at the cut
    // Held sessions: the sessions of workers SIGSTOPped or cut off (pid, session at the fault) and, per learner
    // session, its loss counters (they restart with each learner session).
    struct HeldSession {
      int worker = 0, pid = 0;
      bool cut = false;            // a link cut (else a SIGSTOP)
      double hold_s = 0;
      bool declared_lost = false, reregistered = false, killed_later = false, learner_killed = false;
      Clock::time_point until{};  // end of the hold
    };
    std::map<std::uint64_t, HeldSession> held_sessions;  // worker session at its SIGSTOP / cut
    struct LostCounters {
      std::uint64_t declared = 0, refused = 0, accepted_after = 0;
    };
    std::map<std::uint64_t, LostCounters> lost_by_learner;  // learner session -> newest counters
    const auto t0 = Clock::now();
    auto next_fault = t0 + std::chrono::milliseconds(static_cast<int>(1000 * a.fault_every_s));
    auto elapsed_s = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
    auto held = [&](int pid) {
      if (stopped.count(pid) != 0) return true;
      for (const auto& [w, p] : cut_pid) {
        if (p == pid) return true;
      }
      return false;
    };
    // One look at the fleet: update counts, loss counters, re-registrations; ends holds that are due.
    auto observe = [&]() -> transport::FleetSnapshot {
      const auto s = observer.snapshot();
      if (s.learner) {
        const std::int64_t u = s.learner->update();
        if (s.learner->learner_session() != session) {
          session = s.learner->learner_session();
          if (u < floor) failures.push_back(fmt::format("a learner session started at update {} < checkpoint {}", u, floor));
        } else if (u < session_update) {
          failures.push_back(fmt::format("the learner's update went back from {} to {} within a session", session_update, u));
        }
        session_update = u;
        max_update = std::max(max_update, u);
        LostCounters& lc = lost_by_learner[s.learner->learner_session()];
        lc.declared = std::max(lc.declared, s.learner->lost_sessions_total());
        lc.refused = std::max(lc.refused, s.learner->dropped_lost_session());
        lc.accepted_after = std::max(lc.accepted_after, s.learner->accepted_after_lost());
        for (std::uint64_t ls : s.learner->lost_sessions()) {
          auto it = held_sessions.find(ls);
          if (it != held_sessions.end()) it->second.declared_lost = true;
        }
      }
      // A held worker's process heard again with another session: it re-registered.
      for (const auto& [id, wv] : s.workers) {
        for (auto& [sess, rec] : held_sessions) {
          if (rec.pid == wv.status.pid() && sess != wv.status.worker_session() && !held(rec.pid)) {
            rec.reregistered = true;
          }
        }
      }
      for (auto it = stopped.begin(); it != stopped.end();) {
        if (Clock::now() >= it->second) {
          ::kill(it->first, SIGCONT);
          it = stopped.erase(it);
        } else {
          ++it;
        }
      }
      for (auto it = cut.begin(); it != cut.end();) {
        if (Clock::now() >= it->second) {
          hosts->set_worker_link(it->first, true);
          spdlog::info("chaos: link of worker {} up", it->first);
          cut_pid.erase(it->first);
          it = cut.erase(it);
        } else {
          ++it;
        }
      }
      return s;
    };
    bool first_fault = true;
    while (!stop.load() && elapsed_s() < 60.0 * a.minutes && fleet.running()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      const auto s = observe();
      if (Clock::now() < next_fault) continue;
      const double gap = a.fault_every_s * (0.5 + std::uniform_real_distribution<double>(0, 1)(rng));
      next_fault = Clock::now() + std::chrono::milliseconds(static_cast<int>(1000 * gap));
      const std::string log = slurp(flog);
      int kind = static_cast<int>(rng() % 100);
      const int w = 1 + static_cast<int>(rng() % static_cast<std::uint64_t>(a.workers));
      // Fault mix: SIGKILL a worker 40 %, SIGSTOP one 30 %, SIGKILL the learner 30 %; with --netns the first fault is
      // a cut longer than the worker timeout (so every run checks a session close) and then 30 % are cuts, the rest
      // scaled (kill 30 %, stop 20 %, learner 20 %).
      enum class Fault { kKillWorker, kStopWorker, kKillLearner, kCut } fault;
      if (!hosts) {
        fault = kind < 40 ? Fault::kKillWorker : kind < 70 ? Fault::kStopWorker : Fault::kKillLearner;
      } else {
        fault = first_fault || kind < 30 ? Fault::kCut
                : kind < 60              ? Fault::kKillWorker
                : kind < 80              ? Fault::kStopWorker
                                         : Fault::kKillLearner;
      }
      const int pid = last_started_pid(log, fmt::format("worker {}", w));
      // The worker's session, from its heartbeat (the observer's newest view of that pid).
      std::uint64_t sess = 0;
      bool heard = false;  // its heartbeat is fresh: a live process (not one SIGKILLed and not yet restarted)
      for (const auto& [id, wv] : s.workers) {
        if (wv.status.pid() == pid) {
          sess = wv.status.worker_session();
          heard = !wv.lost;
        }
      }
      if (fault == Fault::kKillWorker) {
        if (pid > 0 && !held(pid) && ::kill(pid, SIGKILL) == 0) {
          ++worker_kills;
          for (auto& [hs, rec] : held_sessions) rec.killed_later |= rec.pid == pid;
          spdlog::info("chaos: SIGKILL worker {} (pid {})", w, pid);
        }
      } else if (fault == Fault::kStopWorker) {
        if (pid > 0 && !held(pid) && ::kill(pid, SIGSTOP) == 0) {
          ++worker_stops;
          const int hold_ms = 500 + static_cast<int>(rng() % 5000);
          stopped[pid] = Clock::now() + std::chrono::milliseconds(hold_ms);
          if (sess != 0 && heard) {
            held_sessions[sess] =
                HeldSession{.worker = w, .pid = pid, .cut = false, .hold_s = hold_ms / 1000.0, .until = stopped[pid]};
          }
          spdlog::info("chaos: SIGSTOP worker {} (pid {}) for {:.1f} s", w, pid, hold_ms / 1000.0);
        }
      } else if (fault == Fault::kCut) {
        const int hold_ms = first_fault ? static_cast<int>(1000 * (a.worker_timeout_s + 1.5))
                                        : 500 + static_cast<int>(rng() % 5000);
        if (pid > 0 && sess != 0 && heard && !held(pid) && ::kill(pid, 0) == 0) {
          first_fault = false;
          hosts->set_worker_link(w, false);
          ++link_cuts;
          cut[w] = Clock::now() + std::chrono::milliseconds(hold_ms);
          held_sessions[sess] =
              HeldSession{.worker = w, .pid = pid, .cut = true, .hold_s = hold_ms / 1000.0, .until = cut[w]};
          cut_pid[w] = pid;
          spdlog::info("chaos: link of worker {} (pid {}, session {:016x}) down for {:.1f} s", w, pid, sess,
                       hold_ms / 1000.0);
        }
      } else {
        // Only a learner that has resumed and published (so every kill is matched by one "resumed from" line).
        const int lpid = last_started_pid(log, "learner");
        const bool settled = session != session_at_kill &&
                             resumed_updates(slurp(run / "learner.log")).size() == kill_checkpoints.size();
        if (settled && lpid > 0 && ::kill(lpid, SIGKILL) == 0) {
          session_at_kill = session;
          ++learner_kills;
          // A session held now (or until 2 s ago: the loss may not have reached this observer yet), or declared lost
          // and not yet re-registered, had its fate in a learner that is gone: the next one never saw it (it neither
          // closes it nor tells the worker to re-register).
          for (auto& [hs, rec] : held_sessions) {
            rec.learner_killed |= Clock::now() < rec.until + std::chrono::seconds(2) ||
                                  (rec.declared_lost && !rec.reregistered);
          }
          // Wait for the kill to take effect (the supervisor reaps it), then the checkpoint left behind must load.
          transport::wait_until([&] { return ::kill(lpid, 0) != 0; }, 10);
          try {
            const std::int64_t c = config::read_checkpoint(ckpt).update();
            if (!kill_checkpoints.empty() && c < kill_checkpoints.back()) {
              failures.push_back(fmt::format("checkpoint went back from {} to {}", kill_checkpoints.back(), c));
            }
            kill_checkpoints.push_back(c);
            updates_lost += std::max<std::int64_t>(0, max_update - c);
            floor = c;
            spdlog::info("chaos: SIGKILL learner (pid {}) at update ~{}; checkpoint {} loads", lpid, max_update, c);
          } catch (const std::exception& e) {
            failures.push_back(fmt::format("after learner kill {}: {}", learner_kills, e.what()));
          }
        }
      }
    }
    for (const auto& [pid, when] : stopped) ::kill(pid, SIGCONT);
    stopped.clear();
    for (const auto& [w, when] : cut) hosts->set_worker_link(w, true);
    cut.clear();
    cut_pid.clear();
    // Let the last restarted learner resume (its "resumed from" line) and the last held workers come back (they
    // re-register once the learner's stats reach them) before stopping.
    auto pending = [&] {
      for (const auto& [sess, rec] : held_sessions) {
        if (rec.declared_lost && !rec.reregistered && !rec.killed_later && !rec.learner_killed) return true;
      }
      return false;
    };
    transport::wait_until(
        [&] {
          observe();
          return resumed_updates(slurp(run / "learner.log")).size() >= kill_checkpoints.size() && !pending();
        },
        60);
    fleet.signal(SIGINT);
    const auto st = fleet.wait(120);
    if (!st || !exited_ok(*st)) {
      failures.push_back("fleet up did not end cleanly: " + (st ? describe_status(*st) : std::string("still running")));
    }
    const std::string fleet_log = slurp(flog);
    for (int p : started_pids(fleet_log)) {
      if (::kill(p, 0) == 0) failures.push_back(fmt::format("process {} is still alive", p));
    }
    if (::kill(-fleet.pid(), 0) == 0) failures.push_back("a process of the fleet's group is still alive");
    if (hosts) {
      for (int w = 1; w <= a.workers; ++w) {
        for (int p : hosts->worker_pids(w)) {
          failures.push_back(fmt::format("process {} is left on worker host {}", p, w));
        }
      }
      discovery->stop(5);
    }
    std::int64_t final_update = -1;
    try {
      final_update = config::read_checkpoint(ckpt).update();
      if (!kill_checkpoints.empty() && final_update < kill_checkpoints.back()) {
        failures.push_back(fmt::format("final checkpoint {} < checkpoint {} after the last kill", final_update,
                                       kill_checkpoints.back()));
      }
    } catch (const std::exception& e) {
      failures.push_back(std::string("final checkpoint: ") + e.what());
    }
    const std::vector<std::int64_t> resumed = resumed_updates(slurp(run / "learner.log"));
    if (resumed != kill_checkpoints) {
      std::string r, k;
      for (auto v : resumed) r += fmt::format(" {}", v);
      for (auto v : kill_checkpoints) k += fmt::format(" {}", v);
      failures.push_back(fmt::format("learner restarts resumed at [{} ] but the kills left checkpoints [{} ]", r, k));
    }
    // No transition accepted from a session after its loss; every held worker declared lost came back under a new
    // session (unless it was SIGKILLed later, which the supervisor handles with a new process, or the learner that
    // declared it was killed); every cut well past the worker timeout closed the session.
    LostCounters lost_total;
    for (const auto& [ls, lc] : lost_by_learner) {
      lost_total.declared += lc.declared;
      lost_total.refused += lc.refused;
      lost_total.accepted_after += lc.accepted_after;
      if (lc.accepted_after > 0) {
        failures.push_back(fmt::format("learner session {:016x} accepted {} transitions from sessions it had declared lost",
                                       ls, lc.accepted_after));
      }
    }
    int stops_declared = 0, stops_reregistered = 0;
    int long_cuts = 0, long_cuts_closed = 0, short_cuts = 0, short_cuts_closed = 0, cuts_reregistered = 0;
    constexpr double kMargin_s = 1.0;  // heartbeat period, stats period and scheduling slack on a loaded machine
    for (const auto& [sess, rec] : held_sessions) {
      const bool exempt = rec.killed_later || rec.learner_killed;
      if (rec.cut) {
        if (rec.hold_s > a.worker_timeout_s + kMargin_s) {
          ++long_cuts;
          long_cuts_closed += rec.declared_lost ? 1 : 0;
          if (!rec.declared_lost && !exempt) {
            failures.push_back(fmt::format("worker {} (pid {}) was cut off for {:.1f} s (> --worker-timeout {} s) but its "
                                           "session {:016x} was not declared lost", rec.worker, rec.pid, rec.hold_s,
                                           a.worker_timeout_s, sess));
          }
        } else if (rec.hold_s < a.worker_timeout_s - kMargin_s) {
          ++short_cuts;
          short_cuts_closed += rec.declared_lost ? 1 : 0;
        }
        cuts_reregistered += rec.declared_lost && rec.reregistered ? 1 : 0;
      } else if (rec.declared_lost) {
        ++stops_declared;
        stops_reregistered += rec.reregistered ? 1 : 0;
      }
      if (rec.declared_lost && !rec.reregistered && !exempt) {
        failures.push_back(fmt::format("worker {} (pid {}) session {:016x} was declared lost but never re-registered",
                                       rec.worker, rec.pid, sess));
      }
    }
    const auto restarts_at = fleet_log.rfind("fleet: restarts: ");
    const std::string restarts =
        restarts_at == std::string::npos ? "?" : fleet_log.substr(restarts_at + 17, fleet_log.find('\n', restarts_at) - restarts_at - 17);
    const auto last = observer.snapshot();
    const std::string cuts_line =
        hosts ? fmt::format("  link cuts: {} ({} longer than --worker-timeout {} s + {} s: {} closed the session; {} "
                            "shorter than the timeout - {} s: {} closed it); {} cut-off workers re-registered\n",
                            link_cuts, long_cuts, a.worker_timeout_s, kMargin_s, long_cuts_closed, short_cuts,
                            kMargin_s, short_cuts_closed, cuts_reregistered)
              : std::string();
    print_stdout(fmt::format(
        "chaos: {:.1f} min, {} workers{}, seed {}: {} worker SIGKILLs, {} worker SIGSTOP/SIGCONTs, {} learner SIGKILLs{}\n"
        "  restarts: {}\n"
        "  final checkpoint update {} (highest update seen {}); updates lost to learner kills {}\n"
        "  dropped by the learner (last session): stale {}, unknown version {}, malformed {}\n"
        "  lost sessions: {} declared lost by the learners ({} of them SIGSTOPped here, {} re-registered), {} transitions "
        "refused from them, {} accepted after a loss\n"
        "{}"
        "  invariants: {}\n",
        elapsed_s() / 60.0, a.workers, hosts ? " on network-namespace hosts" : "", a.seed, worker_kills, worker_stops,
        learner_kills, hosts ? fmt::format(", {} link cuts", link_cuts) : std::string(), restarts, final_update,
        max_update, updates_lost, last.learner ? last.learner->dropped_stale() : 0,
        last.learner ? last.learner->dropped_unknown_version() : 0,
        last.learner ? last.learner->dropped_malformed() : 0, lost_total.declared, stops_declared, stops_reregistered,
        lost_total.refused, lost_total.accepted_after, cuts_line, failures.empty() ? "all hold" : fmt::format("{} FAILED", failures.size())));
    for (const auto& f : failures) spdlog::error("chaos: {}", f);
    if (!failures.empty()) throw Error(fmt::format("chaos: {} invariant(s) failed; run folder {}", failures.size(), run.string()));
    discovery.reset();
    hosts.reset();  // its `ip` commands log into the run folder
    if (a.run_dir.empty()) {
      std::error_code ec;
      fs::remove_all(run, ec);
    }
  });
}

}  // namespace

void add_chaos_command(CLI::App& app) {
  auto args = std::make_shared<ChaosArgs>();
  CLI::App* sub = app.add_subcommand("chaos", "Chaos soak: train a local fleet under seeded kills and stops, check invariants");
  sub->add_option("--minutes", args->minutes, "Length of the fault schedule")->capture_default_str();
  sub->add_option("--workers", args->workers, "Rollout workers")->capture_default_str();
  sub->add_option("--seed", args->seed, "Seed of the fault schedule")->capture_default_str();
  sub->add_option("--preset", args->preset, casrl::config::preset_choices())->capture_default_str();
  sub->add_option("--run-dir", args->run_dir, "Run folder (default: a temporary one, removed when all holds)");
  sub->add_option("--domain", args->domain, "DDS domain (default $CASRL_DOMAIN, else 0)");
  sub->add_option("--fault-every", args->fault_every_s, "Mean seconds between faults")->capture_default_str();
  sub->add_flag("--netns", args->netns,
                "Hosts in network namespaces (learner + discovery server on one, a worker per other); also cut a "
                "worker's link for 0.5-5.5 s (needs root; exit 77 where namespaces are not allowed)");
  sub->add_option("--worker-timeout", args->worker_timeout_s,
                  "The learner's --worker-timeout (a cut longer than this must close the worker's session)")
      ->capture_default_str();
  sub->callback([args] {
    try {
      run_chaos(*args);
    } catch (const NetnsUnavailable& e) {
      print_stdout(fmt::format("SKIP: {}\n", e.what()));
      std::exit(77);
    }
  });
}

}  // namespace casrl::cli
