// Learner and workers as separate processes over DDS on this machine: training advances the workers' policy
// version; SIGKILLed workers are reported lost and training goes on; a restarted worker acts only with the
// newest weights; a SIGKILLed learner resumes from its checkpoint and republishes; malformed, non-finite,
// foreign and stale samples are rejected and counted; scenario commands change a running worker; the fleet
// launcher trains to a target and leaves a checkpoint.
#include <casrl.h>
#include <catch2/catch.hpp>
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "../support/fleet.h"
#include "../support/prometheus_text.h"
#include "config/checkpoint.h"
#include "config/config.h"
#include "rl/learner_core.h"
#include "transport/codec.h"

using casrl::testing::Fleet;
namespace fs = std::filesystem;
namespace wire = casrl::wire;
namespace transport = casrl::transport;

namespace {

// Each test case its own DDS domain, so nothing leaks between them (or other fleets on this machine).
// CASRL_TEST_DOMAIN_BASE moves the whole block, so two checkouts can run their fleet tests at once.
const int kDomainBase = casrl::testing::domain_base();

bool has_worker(const std::vector<std::uint32_t>& v, std::uint32_t id) {
  return std::find(v.begin(), v.end(), id) != v.end();
}

}  // namespace

TEST_CASE("a learner and two workers over DDS train and the workers' policy version advances", "[fleet]") {
  Fleet f(kDomainBase + 1, "train");
  f.start_learner();
  f.start_worker(1);
  f.start_worker(2);
  const bool advanced = f.wait_for(
      [](const auto& s) { return Fleet::update(s) >= 5 && Fleet::version(s, 1) >= 3 && Fleet::version(s, 2) >= 3; },
      60);
  INFO(f.all_logs());
  REQUIRE(advanced);
  const auto s = f.snapshot();
  REQUIRE(s.learner->matched_workers() >= 2);
  REQUIRE(has_worker(s.learner->live_workers(), 1));
  REQUIRE(has_worker(s.learner->live_workers(), 2));
  REQUIRE(s.learner->dropped_malformed() == 0);
  REQUIRE(s.learner->dropped_nonfinite() == 0);
  REQUIRE(s.learner->dropped_wrong_net() == 0);
  REQUIRE(s.learner->batches_lost() == 0);  // flow control keeps the rate far below what DDS can carry
  REQUIRE(s.learner->dropped_overflow() == 0);  // ... and the workers deliver only what the memory needs
  std::uint64_t accepted = 0;
  for (auto n : s.learner->policy_lag().counts()) accepted += n;
  REQUIRE(accepted >= 5 * 256);  // five memories of the tiny preset
  REQUIRE(s.learner->samples_total() >= 5 * 256);
  REQUIRE(s.workers.at(1).status.state() != "waiting for weights");

  // SIGTERM: the learner checkpoints the update it reached and exits 0.
  f.proc("learner").signal(SIGTERM);
  const auto st = f.proc("learner").wait(30);
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));
  const casrl::config::Checkpoint ck = casrl::config::read_checkpoint(f.run_dir() / "checkpoint.ckpt");
  REQUIRE(ck.update() >= 5);
  REQUIRE(casrl::testing::slurp(f.run_dir() / "learner_log.csv").find("update,wall_s,samples") == 0);
}

TEST_CASE("a worker killed with SIGKILL is reported lost while the learner keeps training", "[fleet]") {
  Fleet f(kDomainBase + 2, "kill-worker");
  f.start_learner();
  f.start_worker(1);
  f.start_worker(2);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::version(s, 1) >= 2 && Fleet::version(s, 2) >= 2; }, 60));
  f.proc("worker-2").signal(SIGKILL);
  REQUIRE(f.proc("worker-2").wait(10).has_value());
  // The learner notices the silent heartbeat (3 s timeout) and goes on with worker 1 alone.
  const bool lost = f.wait_for(
      [](const auto& s) { return s.learner && has_worker(s.learner->lost_workers(), 2); }, 20);
  INFO(f.all_logs());
  REQUIRE(lost);
  const std::int64_t u = Fleet::update(f.snapshot());
  REQUIRE(f.wait_for([u](const auto& s) { return Fleet::update(s) >= u + 5 && Fleet::version(s, 1) >= u + 4; }, 60));
  REQUIRE(has_worker(f.snapshot().learner->live_workers(), 1));
  REQUIRE(f.log("learner").find("worker 2 lost") != std::string::npos);
  REQUIRE(f.proc("learner").running());
}

TEST_CASE("a restarted worker acts only with the newest weights before it publishes", "[fleet]") {
  Fleet f(kDomainBase + 3, "restart-worker");
  // The first batch of every worker session, as seen by a third reader of the trajectory topic.
  std::mutex mu;
  std::map<std::uint64_t, std::int64_t> first_min_version;  // worker session -> min step version of its 1st batch
  std::map<std::uint64_t, std::uint32_t> session_worker;
  transport::Reader<wire::TrajectoryBatch> tap(f.participant(), transport::Topic::kTrajectories,
                                               [&](wire::TrajectoryBatch& b) {
                                                 std::lock_guard<std::mutex> lock(mu);
                                                 if (first_min_version.count(b.worker_session())) return;
                                                 std::int64_t m = std::numeric_limits<std::int64_t>::max();
                                                 for (auto v : b.step_versions()) m = std::min(m, v);
                                                 first_min_version[b.worker_session()] = m;
                                                 session_worker[b.worker_session()] = b.worker_id();
                                               });
  f.start_learner();
  f.start_worker(1);
  f.start_worker(2);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::version(s, 2) >= 3; }, 60));
  const std::uint64_t old_session = f.snapshot().workers.at(2).status.worker_session();
  f.proc("worker-2").signal(SIGKILL);
  REQUIRE(f.proc("worker-2").wait(10).has_value());
  // Training goes on with worker 1; the learner's version when the new worker starts is the floor.
  const std::int64_t u0 = Fleet::update(f.snapshot());
  REQUIRE(f.wait_for([u0](const auto& s) { return Fleet::update(s) >= u0 + 3; }, 60));
  const std::int64_t floor_version = Fleet::update(f.snapshot());
  f.start_worker(2);
  const bool back = f.wait_for(
      [&](const auto& s) {
        auto it = s.workers.find(2);
        return it != s.workers.end() && it->second.status.worker_session() != old_session &&
               it->second.status.batches_sent() >= 2;
      },
      60);
  INFO(f.all_logs());
  REQUIRE(back);
  const std::uint64_t new_session = f.snapshot().workers.at(2).status.worker_session();
  REQUIRE(casrl::testing::Fleet::version(f.snapshot(), 2) >= floor_version);
  bool seen = false;
  REQUIRE(f.wait_for(
      [&](const auto&) {
        std::lock_guard<std::mutex> lock(mu);
        seen = first_min_version.count(new_session) > 0;
        return seen;
      },
      20));
  std::lock_guard<std::mutex> lock(mu);
  INFO("first batch of the new session acted with versions >= " << first_min_version[new_session]);
  REQUIRE(first_min_version[new_session] >= floor_version);
  REQUIRE(session_worker[new_session] == 2);
  // The restarted worker said it had weights before it started acting.
  const std::string wlog = f.log("worker-2");
  REQUIRE(wlog.find("waiting for weights") != std::string::npos);
  REQUIRE(wlog.find("received; acting") != std::string::npos);
  REQUIRE(wlog.find("waiting for weights") < wlog.find("received; acting"));
}

TEST_CASE("a SIGKILLed learner restarts from its checkpoint and the workers continue with its weights", "[fleet]") {
  Fleet f(kDomainBase + 4, "restart-learner", {"checkpoint_every=3"});
  f.start_learner();
  f.start_worker(1);
  f.start_worker(2);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::update(s) >= 8; }, 60));
  const std::uint64_t old_session = f.snapshot().learner->learner_session();
  f.proc("learner").signal(SIGKILL);
  REQUIRE(f.proc("learner").wait(10).has_value());
  const casrl::config::Checkpoint ck = casrl::config::read_checkpoint(f.run_dir() / "checkpoint.ckpt");
  const std::int64_t c = ck.update();
  REQUIRE(c >= 6);
  REQUIRE(c % 3 == 0);
  f.start_learner();
  const bool resumed = f.wait_for(
      [&](const auto& s) {
        return s.learner && s.learner->learner_session() != old_session && Fleet::update(s) >= c + 4 &&
               Fleet::version(s, 1) >= c + 3 && Fleet::version(s, 2) >= c + 3;
      },
      60);
  INFO(f.all_logs());
  REQUIRE(resumed);
  REQUIRE(f.log("learner").find("resumed from") != std::string::npos);
  REQUIRE(f.log("learner").find("at update " + std::to_string(c)) != std::string::npos);
  // The workers followed the new session (they held newer versions than the checkpoint before the kill).
  REQUIRE(f.log("worker-1").find("new learner session") != std::string::npos);
}

namespace {

// A valid one-segment batch with `steps` steps acted with `version` (n = 1 other agent per step).
wire::TrajectoryBatch make_batch(std::uint32_t worker, std::uint64_t net, std::int64_t version, int steps,
                                 std::uint64_t seq) {
  casrl::rl::Segment seg;
  seg.worker_id = worker;
  seg.steps.resize(static_cast<std::size_t>(steps));
  for (auto& t : seg.steps) {
    t.host = {0.5f, 0.1f, 0.2f, 0.3f};
    t.n = 1;
    t.other.assign(7, 0.25f);
    t.action = 3;
    t.logp = -2.3f;
    t.value = 0.1f;
    t.reward = 0.01f;
    t.ret = 0.1f;
    t.adv = 0.0f;
    t.policy_version = version;
  }
  wire::TrajectoryBatch b;
  b.worker_id(worker);
  b.worker_session(777);
  b.seq(seq);
  b.net_hash(net);
  b.scenario_id("injected");
  transport::append_segment(seg, b);
  return b;
}

}  // namespace

TEST_CASE("malformed, non-finite, foreign and stale samples from a test publisher are rejected and counted",
          "[fleet]") {
  Fleet f(kDomainBase + 5, "inject");
  f.start_learner({"--max-policy-lag", "2"});
  f.start_worker(1);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::update(s) >= 6; }, 60));
  const std::uint64_t net = casrl::rl::net_hash(casrl::config::compose("tiny", "", {}));
  transport::Writer<wire::TrajectoryBatch> evil(f.participant(), transport::Topic::kTrajectories);
  REQUIRE(casrl::transport::wait_until([&] { return evil.matched() >= 1; }, 20));
  const auto before = *f.snapshot().learner;

  std::uint64_t seq = 0;
  wire::TrajectoryBatch sizes = make_batch(900, net, 1, 5, seq++);
  sizes.step_floats().pop_back();  // one float short
  wire::TrajectoryBatch segs = make_batch(900, net, 1, 5, seq++);
  segs.segments().push_back(7);  // not 4 fields per segment
  wire::TrajectoryBatch action = make_batch(900, net, 1, 5, seq++);
  action.step_ints()[1] = 99;  // no such action
  wire::TrajectoryBatch nan = make_batch(900, net, 1, 5, seq++);
  nan.step_floats()[3] = std::nanf("");
  wire::TrajectoryBatch foreign = make_batch(900, net ^ 1, 1, 5, seq++);
  wire::TrajectoryBatch stale = make_batch(900, net, 0, 7, seq++);         // version 0: lag >= 6 > 2
  wire::TrajectoryBatch future = make_batch(900, net, 1000000, 11, seq++);  // never published
  for (auto* b : {&sizes, &segs, &action, &nan, &foreign, &stale, &future}) REQUIRE(evil.write(*b));
  REQUIRE(evil.wait_acked(10));

  const bool counted = f.wait_for(
      [&](const auto& s) {
        const auto& l = *s.learner;
        return l.dropped_malformed() >= before.dropped_malformed() + 3 &&
               l.dropped_nonfinite() >= before.dropped_nonfinite() + 1 &&
               l.dropped_wrong_net() >= before.dropped_wrong_net() + 1 &&
               l.dropped_stale() >= before.dropped_stale() + 7 &&
               l.dropped_unknown_version() >= before.dropped_unknown_version() + 11;
      },
      20);
  INFO(f.all_logs());
  REQUIRE(counted);
  const auto after = *f.snapshot().learner;
  REQUIRE(after.dropped_malformed() == before.dropped_malformed() + 3);
  REQUIRE(after.dropped_nonfinite() == before.dropped_nonfinite() + 1);
  REQUIRE(after.dropped_wrong_net() == before.dropped_wrong_net() + 1);
  REQUIRE(after.dropped_unknown_version() == before.dropped_unknown_version() + 11);
  // The learner is unharmed: it keeps training on the real worker's data.
  const std::int64_t u = Fleet::update(f.snapshot());
  REQUIRE(f.wait_for([u](const auto& s) { return Fleet::update(s) >= u + 3; }, 60));
  REQUIRE(f.proc("learner").running());
  REQUIRE(f.log("learner").find("malformed trajectory batch from worker 900") != std::string::npos);
}

TEST_CASE("without flow control the workers' surplus overflows the bounded intake queue and is counted",
          "[fleet]") {
  Fleet f(kDomainBase + 11, "overflow");
  f.start_learner({"--no-flow-control", "--queue", "300"});
  f.start_worker(1);
  f.start_worker(2);
  const bool overflowed = f.wait_for(
      [](const auto& s) { return Fleet::update(s) >= 5 && s.learner->dropped_overflow() > 0; }, 60);
  INFO(f.all_logs());
  REQUIRE(overflowed);
  const auto l = *f.snapshot().learner;
  REQUIRE(l.queue_depth() <= 300);
  REQUIRE(f.proc("learner").running());
}

TEST_CASE("casrl scenario set changes what a running worker simulates, and only that worker", "[fleet]") {
  Fleet f(kDomainBase + 6, "scenario");
  std::mutex mu;
  std::set<std::pair<std::uint32_t, std::string>> scenarios;  // (worker, scenario_id) seen on trajectories
  transport::Reader<wire::TrajectoryBatch> tap(f.participant(), transport::Topic::kTrajectories,
                                               [&](wire::TrajectoryBatch& b) {
                                                 std::lock_guard<std::mutex> lock(mu);
                                                 scenarios.emplace(b.worker_id(), b.scenario_id());
                                               });
  f.start_learner();
  f.start_worker(1);
  f.start_worker(2);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::version(s, 1) >= 1 && Fleet::version(s, 2) >= 1; }, 60));
  const std::string before1 = f.snapshot().workers.at(1).status.scenario_id();
  REQUIRE(before1.find("family=mixed") != std::string::npos);
  auto& cli = f.start("scenario-cli", {casrl::testing::kCliExe, "scenario", "set", "--worker", "2", "--family",
                                       "circle", "--agents", "3-5", "--mix", "0,1,0", "--seed", "9", "--domain",
                                       std::to_string(kDomainBase + 6)});
  const auto st = cli.wait(60);
  INFO(f.all_logs());
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));
  const std::string want = "family=circle agents=3-5 mix=0.00/1.00/0.00 seed=9";
  REQUIRE(f.log("scenario-cli").find("worker 2: " + want) != std::string::npos);
  REQUIRE(f.wait_for([&](const auto& s) { return s.workers.at(2).status.scenario_id() == want; }, 10));
  REQUIRE(f.snapshot().workers.at(1).status.scenario_id() == before1);
  // The new scenario's samples reach the learner labelled with it, and the worker keeps training.
  const bool labelled = f.wait_for(
      [&](const auto&) {
        std::lock_guard<std::mutex> lock(mu);
        return scenarios.count({2, want}) > 0;
      },
      30);
  REQUIRE(labelled);
  const std::int64_t v = Fleet::version(f.snapshot(), 2);
  REQUIRE(f.wait_for([v](const auto& s) { return Fleet::version(s, 2) >= v + 2; }, 60));

  // --all reaches every worker.
  auto& all = f.start("all-cli", {casrl::testing::kCliExe, "scenario", "set", "--all", "--seed", "11", "--domain",
                                  std::to_string(kDomainBase + 6)});
  const auto ast = all.wait(60);
  INFO(f.log("all-cli"));
  INFO(casrl::transport::render_text(f.snapshot()));
  REQUIRE(ast.has_value());
  REQUIRE(casrl::exited_ok(*ast));
  REQUIRE(f.wait_for(
      [](const auto& s) {
        return s.workers.at(1).status.scenario_id().find("seed=11") != std::string::npos &&
               s.workers.at(2).status.scenario_id() == "family=circle agents=3-5 mix=0.00/1.00/0.00 seed=11";
      },
      10));

  // A bad command is refused by the CLI with a message naming the problem (nothing is sent).
  auto& bad = f.start("bad-cli", {casrl::testing::kCliExe, "scenario", "set", "--worker", "2", "--family", "maze",
                                  "--domain", std::to_string(kDomainBase + 6)});
  const auto bst = bad.wait(30);
  REQUIRE(bst.has_value());
  REQUIRE(WEXITSTATUS(*bst) == 2);
  REQUIRE(f.log("bad-cli").find("unknown scenario family 'maze'") != std::string::npos);

  // A bad command from another sender reaches the worker, which refuses it, says why and runs on unchanged.
  transport::Writer<wire::ScenarioCommand> raw(f.participant(), transport::Topic::kScenarioCommands);
  REQUIRE(casrl::transport::wait_until([&] { return raw.matched() >= 2; }, 20));
  wire::ScenarioCommand c;
  c.worker_id(1);
  c.command_id(std::numeric_limits<std::uint64_t>::max() - 1);
  c.min_agents(5);
  c.max_agents(2);
  const std::string unchanged = f.snapshot().workers.at(1).status.scenario_id();
  const bool refused = f.wait_for(
      [&](const auto& s) {
        raw.write(c);  // resent until seen, as the CLI does
        return s.workers.at(1).status.last_command_id() == c.command_id();
      },
      20);
  REQUIRE(refused);
  REQUIRE(f.snapshot().workers.at(1).status.last_command_error().find("agent range 5-2") != std::string::npos);
  REQUIRE(f.snapshot().workers.at(1).status.scenario_id() == unchanged);
  REQUIRE(f.log("worker-1").find("ignored scenario command") != std::string::npos);
}

TEST_CASE("casrl fleet up trains to the requested update and leaves a checkpoint, and monitor shows it live",
          "[fleet]") {
  Fleet f(kDomainBase + 7, "fleet-up");
  const auto run = f.dir() / "fleet-run";
  auto& fleet = f.start("fleet", {casrl::testing::kCliExe, "fleet", "up", "--workers", "2", "--preset", "tiny",
                                  "--updates", "150", "--set", "ppo.memory_size=1024", "--run-dir", run.string(),
                                  "--domain", std::to_string(kDomainBase + 7)});
  // While it runs: the monitor's one-shot view shows the learner and both workers.
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::update(s) >= 1 && s.workers.size() >= 2; }, 60));
  auto& mon = f.start("monitor", {casrl::testing::kCliExe, "monitor", "--once", "--domain",
                                  std::to_string(kDomainBase + 7)});
  REQUIRE(mon.wait(30).has_value());
  const bool still_running = fleet.running();  // the monitor must have seen a live fleet
  const auto st = fleet.wait(120 * casrl::testing::kSlowdown);  // 150 updates: slower under TSan
  INFO(f.all_logs());
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));
  const std::string view = f.log("monitor");
  REQUIRE(still_running);
  REQUIRE(view.find("learner   training") != std::string::npos);
  REQUIRE(view.find("samples/s in,") != std::string::npos);
  REQUIRE(view.find("family=mixed") != std::string::npos);
  REQUIRE(f.log("fleet").find("fleet up: learner matched 2 workers") != std::string::npos);
  const casrl::config::Checkpoint ck = casrl::config::read_checkpoint(run / "checkpoint.ckpt");
  REQUIRE(ck.update() == 150);
  REQUIRE(fs::exists(run / "worker-1.log"));
  REQUIRE(fs::exists(run / "worker-2.log"));
}

TEST_CASE("Ctrl-C on casrl fleet up stops every process cleanly and the learner checkpoints what it reached",
          "[fleet]") {
  Fleet f(kDomainBase + 8, "fleet-sigint");
  const auto run = f.dir() / "fleet-run";
  auto& fleet = f.start("fleet", {casrl::testing::kCliExe, "fleet", "up", "--workers", "2", "--preset", "tiny",
                                  "--updates", "100000", "--run-dir", run.string(), "--domain",
                                  std::to_string(kDomainBase + 8)});
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::update(s) >= 3 && s.workers.size() >= 2; }, 60));
  std::set<int> pids;
  for (const auto& [id, w] : f.snapshot().workers) pids.insert(w.status.pid());
  fleet.signal(SIGINT);
  const auto st = fleet.wait(60);
  INFO(f.all_logs());
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));
  const casrl::config::Checkpoint ck = casrl::config::read_checkpoint(run / "checkpoint.ckpt");
  REQUIRE(ck.update() >= 3);
  REQUIRE(casrl::testing::slurp(run / "learner.log").find("checkpoint") != std::string::npos);
  for (int pid : pids) REQUIRE(::kill(pid, 0) == -1);  // the workers are gone too
  for (int id : {1, 2}) {
    REQUIRE(casrl::testing::slurp(run / ("worker-" + std::to_string(id) + ".log")).find("stopped") !=
            std::string::npos);
  }
}

namespace {

// The update of the last row of a learner_log.csv (-1 when it has none).
std::int64_t last_logged_update(const fs::path& csv) {
  std::istringstream in(casrl::testing::slurp(csv));
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != 'u') last = line;
  }
  return last.empty() ? -1 : std::stoll(last.substr(0, last.find(',')));
}

// `casrl fleet up` (tiny, 2 workers, open-ended) started with `spawn`; once it trains, `stop` ends it. Then: the
// fleet exits 0, the checkpoint loads at the update the learner reached (its log's last row; the update in flight
// when the stop came is finished, so it is the update seen at the stop or the next), and no process is left.
void check_fleet_stops_cleanly(Fleet& f, int domain, const casrl::SpawnOptions& spawn,
                               const std::function<void(casrl::Subprocess&)>& stop) {
  const auto run = f.dir() / "fleet-run";
  auto& fleet = f.start("fleet", {casrl::testing::kCliExe, "fleet", "up", "--workers", "2", "--preset", "tiny",
                                  "--updates", "100000", "--run-dir", run.string(), "--domain",
                                  std::to_string(domain)},
                        spawn);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::update(s) >= 3 && s.workers.size() >= 2; }, 60));
  std::set<int> pids;
  for (const auto& [id, w] : f.snapshot().workers) pids.insert(w.status.pid());
  const std::string flog = casrl::testing::slurp(run / "fleet.log");
  const auto at = flog.find("learner (pid ");
  REQUIRE(at != std::string::npos);  // the fleet's own log is in the run folder whatever its stdout is
  pids.insert(std::stoi(flog.substr(at + 13)));
  const std::int64_t seen = Fleet::update(f.snapshot());
  stop(fleet);
  const auto st = fleet.wait(90);
  INFO(f.all_logs() << "\n----- fleet.log\n" << casrl::testing::slurp(run / "fleet.log"));
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));
  const casrl::config::Checkpoint ck = casrl::config::read_checkpoint(run / "checkpoint.ckpt");
  REQUIRE(ck.update() >= seen);
  REQUIRE(ck.update() == last_logged_update(run / "learner_log.csv"));
  REQUIRE(casrl::testing::slurp(run / "learner.log").find("checkpoint") != std::string::npos);
  for (int pid : pids) {
    INFO("pid " << pid);
    REQUIRE(::kill(pid, 0) == -1);
  }
  for (int id : {1, 2}) {
    REQUIRE(casrl::testing::slurp(run / ("worker-" + std::to_string(id) + ".log")).find("stopped") !=
            std::string::npos);
  }
}

}  // namespace

TEST_CASE("SIGHUP to the fleet's process group (a closed terminal) leaves a checkpoint and no process", "[fleet]") {
  Fleet f(kDomainBase + 13, "fleet-sighup");
  casrl::SpawnOptions spawn;
  spawn.new_process_group = true;  // the fleet and its children: what a terminal's session would hang up
  check_fleet_stops_cleanly(f, kDomainBase + 13, spawn, [](casrl::Subprocess& fleet) {
    fleet.signal_group(SIGHUP);
  });
  auto& fleet = f.proc("fleet");
  REQUIRE(::kill(-fleet.pid(), 0) == -1);  // nothing is left in the group
}

TEST_CASE("a fleet whose stdout pipe was closed stops on Ctrl-C with a checkpoint", "[fleet]") {
  Fleet f(kDomainBase + 14, "fleet-pipe");
  int p[2];
  REQUIRE(::pipe2(p, O_CLOEXEC) == 0);
  casrl::SpawnOptions spawn;
  spawn.stdout_fd = p[1];
  spawn.stderr_fd = p[1];
  int reader = p[0];
  check_fleet_stops_cleanly(f, kDomainBase + 14, spawn, [&](casrl::Subprocess& fleet) {
    ::close(p[1]);
    ::close(reader);  // the reader (a `| head`, a dropped `tee`) went away while the fleet ran
    reader = -1;
    fleet.signal(SIGINT);
  });
}

TEST_CASE("a fleet whose stdout is /dev/full stops on Ctrl-C with a checkpoint", "[fleet]") {
  Fleet f(kDomainBase + 15, "fleet-full");
  const int full = ::open("/dev/full", O_WRONLY | O_CLOEXEC);
  REQUIRE(full >= 0);
  casrl::SpawnOptions spawn;
  spawn.stdout_fd = full;
  spawn.stderr_fd = full;
  check_fleet_stops_cleanly(f, kDomainBase + 15, spawn, [](casrl::Subprocess& fleet) { fleet.signal(SIGINT); });
  ::close(full);
}

TEST_CASE("casrl monitor --prometheus serves the fleet's numbers on localhost", "[fleet]") {
  Fleet f(kDomainBase + 9, "prometheus");
  f.start_learner();
  f.start_worker(1);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::update(s) >= 2 && Fleet::version(s, 1) >= 1; }, 60));
  // A free port: bind 0, read it back, close it (a plain socket: a probe server left listening with SO_REUSEPORT
  // once took part of the monitor's connections into a backlog nobody accepts; that was this test's flake).
  // Another process may still take the port before the monitor binds it: the monitor then refuses it (exit 2) and
  // the test picks another.
  int port = -1;
  casrl::Subprocess* monp = nullptr;
  for (int attempt = 0; attempt < 5; ++attempt) {
    port = casrl::testing::free_loopback_port();
    REQUIRE(port > 0);
    monp = &f.start("monitor", {casrl::testing::kCliExe, "monitor", "--domain", std::to_string(kDomainBase + 9),
                                "--prometheus", std::to_string(port), "--duration", "60"});
    const bool listening = casrl::transport::wait_until(
        [&] { return f.log("monitor").find("Prometheus metrics on") != std::string::npos || !monp->running(); }, 30);
    REQUIRE(listening);
    if (monp->running()) break;
  }
  auto& mon = *monp;
  REQUIRE(mon.running());
  // Until the monitor has seen two updates' histograms (the learner's stats come once a second).
  std::string body;
  const bool served = f.wait_for(
      [&](const auto&) {
        body = casrl::testing::scrape(port);
        const std::string count = "\ncasrl_learner_update_duration_seconds_count ";
        const auto at = body.find(count);
        return body.find("casrl_worker_policy_version{worker=\"1\"}") != std::string::npos && at != std::string::npos &&
               std::strtod(body.c_str() + at + count.size(), nullptr) >= 2;
      },
      30);
  INFO(f.all_logs() << body);
  REQUIRE(served);
  const auto prom = casrl::testing::parse_prometheus(body);  // throws, naming the line, on a malformed exposition
  REQUIRE(prom.type.at("casrl_learner_samples_per_second") == "gauge");
  REQUIRE(prom.value("casrl_worker_up", {{"worker", "1"}}) == 1.0);
  REQUIRE(prom.value("casrl_learner_dropped_total", {{"reason", "malformed"}}) == 0.0);
  // Real histograms from the running fleet: the learner's update durations and its transitions' policy lags.
  REQUIRE(prom.type.at("casrl_learner_update_duration_seconds") == "histogram");
  const double updates = *prom.value("casrl_learner_update_duration_seconds_count");
  REQUIRE(updates >= 2);
  REQUIRE(updates <= *prom.value("casrl_learner_update"));
  REQUIRE(*prom.value("casrl_learner_update_duration_seconds_sum") > 0);
  REQUIRE(prom.value("casrl_learner_update_duration_seconds_bucket", {{"le", "+Inf"}}) == updates);
  REQUIRE(prom.value("casrl_learner_update_duration_seconds_bucket", {{"le", "1000"}}) == updates);  // none > 1000 s
  const double lagged = *prom.value("casrl_learner_policy_lag_versions_count");
  REQUIRE(lagged >= 2 * 256);  // two memories of the tiny preset
  REQUIRE(prom.value("casrl_learner_policy_lag_versions_bucket", {{"le", "4"}}) == lagged);  // --max-policy-lag 4
  REQUIRE(*prom.value("casrl_learner_policy_lag_versions_bucket", {{"le", "0"}}) > 0);
  // A second monitor on the same port is refused with a message naming it (it must not share the port).
  auto& second = f.start("monitor-2", {casrl::testing::kCliExe, "monitor", "--domain", std::to_string(kDomainBase + 9),
                                       "--prometheus", std::to_string(port), "--duration", "60"});
  const auto st2 = second.wait(30);
  REQUIRE(st2.has_value());
  REQUIRE(WEXITSTATUS(*st2) == 2);
  REQUIRE(f.log("monitor-2").find("cannot listen on 127.0.0.1:" + std::to_string(port)) != std::string::npos);
  mon.signal(SIGTERM);
  const auto st = mon.wait(20);
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));
}

TEST_CASE("a second learner on the same domain is reported by the first", "[fleet]") {
  Fleet f(kDomainBase + 12, "two-learners");
  f.start_learner();
  REQUIRE(f.wait_for([](const auto& s) { return s.learner.has_value(); }, 30));
  f.start("learner-b", {casrl::testing::kLearnerExe, "--run-dir", (f.dir() / "run-b").string(), "--preset", "tiny",
                        "--domain", std::to_string(kDomainBase + 12), "--no-progress"});
  const bool warned = f.wait_for(
      [&](const auto&) { return f.log("learner").find("another learner") != std::string::npos; }, 30);
  INFO(f.all_logs());
  REQUIRE(warned);
}

TEST_CASE("a learner refuses a corrupt checkpoint in its run folder, names it, and leaves it untouched", "[fleet]") {
  Fleet f(kDomainBase + 10, "corrupt");
  fs::create_directories(f.run_dir());
  const fs::path ck = f.run_dir() / "checkpoint.ckpt";
  {
    std::ofstream out(ck, std::ios::binary);
    out << "CASRLCKP this is not a checkpoint";
  }
  const std::string before = casrl::testing::slurp(ck);
  auto& learner = f.start_learner();
  const auto st = learner.wait(30);
  INFO(f.all_logs());
  REQUIRE(st.has_value());
  REQUIRE(WIFEXITED(*st));
  REQUIRE(WEXITSTATUS(*st) == 3);  // input error
  REQUIRE(f.log("learner").find(ck.string()) != std::string::npos);
  REQUIRE(casrl::testing::slurp(ck) == before);
  // And a bad configuration key is a usage error naming the key, before anything is written.
  auto& bad = f.start("bad-learner", {casrl::testing::kLearnerExe, "--run-dir", (f.dir() / "other").string(),
                                      "--set", "ppo.no_such_key=1"});
  const auto bst = bad.wait(30);
  REQUIRE(bst.has_value());
  REQUIRE(WEXITSTATUS(*bst) == 2);
  REQUIRE(f.log("bad-learner").find("no_such_key") != std::string::npos);
  REQUIRE_FALSE(fs::exists(f.dir() / "other"));
}

namespace {

// A learner (with its stats thread and DDS threads running) and one worker, the learner with `env` hooks; returns
// the learner's exit status once it ends on its own.
std::optional<int> run_learner_until_it_fails(Fleet& f, const std::vector<std::string>& env,
                                              const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {casrl::testing::kLearnerExe, "--run-dir", f.run_dir().string(), "--updates",
                                   "100000"};
  const auto c = f.common_args();
  args.insert(args.end(), c.begin(), c.end());
  args.insert(args.end(), extra.begin(), extra.end());
  casrl::SpawnOptions spawn;
  spawn.env = env;
  auto& learner = f.start("learner", args, spawn);
  f.start_worker(1);
  return learner.wait(90);
}

}  // namespace

TEST_CASE("a learner whose log cannot be written checkpoints, exits 4 and leaves no thread behind", "[fleet]") {
  Fleet f(kDomainBase + 16, "csv-fails");
  const auto st = run_learner_until_it_fails(f, {"CASRL_TEST_FAIL_WRITE=learner_log.csv"});
  INFO(f.all_logs());
  REQUIRE(st.has_value());
  REQUIRE(WIFEXITED(*st));  // not std::terminate (SIGABRT) from a joinable thread
  REQUIRE(WEXITSTATUS(*st) == 4);
  REQUIRE(f.log("learner").find("cannot write " + (f.run_dir() / "learner_log.csv").string()) != std::string::npos);
  // The update reached is kept: the learner wrote its checkpoint before giving up.
  const casrl::config::Checkpoint ck = casrl::config::read_checkpoint(f.run_dir() / "checkpoint.ckpt");
  REQUIRE(ck.update() == 1);
}

TEST_CASE("a learner whose checkpoint cannot be written exits 4, leaves no thread and no partial file", "[fleet]") {
  Fleet f(kDomainBase + 17, "ckpt-fails", {"checkpoint_every=2"});
  const auto st = run_learner_until_it_fails(f, {"CASRL_TEST_FAIL_WRITE=checkpoint.ckpt"});
  INFO(f.all_logs());
  REQUIRE(st.has_value());
  REQUIRE(WIFEXITED(*st));
  REQUIRE(WEXITSTATUS(*st) == 4);
  REQUIRE(f.log("learner").find("cannot write " + (f.run_dir() / "checkpoint.ckpt").string()) != std::string::npos);
  REQUIRE(last_logged_update(f.run_dir() / "learner_log.csv") == 2);  // it trained up to the first checkpoint
  for (const auto& e : fs::directory_iterator(f.run_dir())) {
    INFO(e.path());
    REQUIRE(e.path().filename().string().find("checkpoint") == std::string::npos);  // no checkpoint, no temp file
  }
}

namespace {

// The pid of the last "fleet: started NAME (pid N)" line of a fleet.log (-1 when none).
int last_started_pid(const std::string& fleet_log, const std::string& name) {
  const std::string key = "fleet: started " + name + " (pid ";
  const auto at = fleet_log.rfind(key);
  return at == std::string::npos ? -1 : std::stoi(fleet_log.substr(at + key.size()));
}

}  // namespace

TEST_CASE("casrl fleet up restarts a SIGKILLed worker and, with --restart-learner, a SIGKILLed learner", "[fleet]") {
  Fleet f(kDomainBase + 19, "fleet-supervise", {"checkpoint_every=2"});
  const auto run = f.dir() / "fleet-run";
  auto& fleet = f.start("fleet", {casrl::testing::kCliExe, "fleet", "up", "--workers", "2", "--preset", "tiny",
                                  "--updates", "100000", "--set", "checkpoint_every=2", "--run-dir", run.string(),
                                  "--domain", std::to_string(kDomainBase + 19), "--restart-learner"});
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::update(s) >= 4 && s.workers.size() >= 2; }, 60));
  // A worker dies: the fleet restarts it (same id, new session) and logs and counts the restart.
  const std::uint64_t old_worker = f.snapshot().workers.at(2).status.worker_session();
  REQUIRE(::kill(f.snapshot().workers.at(2).status.pid(), SIGKILL) == 0);
  const bool worker_back = f.wait_for(
      [&](const auto& s) {
        auto it = s.workers.find(2);
        return it != s.workers.end() && it->second.status.worker_session() != old_worker &&
               it->second.status.batches_sent() >= 1;
      },
      60);
  INFO(f.all_logs() << "\n----- fleet.log\n" << casrl::testing::slurp(run / "fleet.log"));
  REQUIRE(worker_back);
  REQUIRE(casrl::testing::slurp(run / "fleet.log").find("worker 2 ended (killed by SIGKILL); restart 1 of 10") !=
          std::string::npos);
  // The learner dies: restarted in the same run folder, it resumes from its checkpoint and training goes on.
  const std::uint64_t old_learner = f.snapshot().learner->learner_session();
  const int lpid = last_started_pid(casrl::testing::slurp(run / "fleet.log"), "learner");
  REQUIRE(lpid > 0);
  REQUIRE(::kill(lpid, SIGKILL) == 0);
  const bool learner_back = f.wait_for(
      [&](const auto& s) {
        return s.learner && s.learner->learner_session() != old_learner && Fleet::update(s) >= 1 &&
               s.learner->samples_total() > 0;
      },
      90);
  const std::string flog = casrl::testing::slurp(run / "fleet.log");
  INFO(flog);
  REQUIRE(learner_back);
  REQUIRE(flog.find("learner ended (killed by SIGKILL); restart 1 of 10") != std::string::npos);
  REQUIRE(last_started_pid(flog, "learner") != lpid);
  REQUIRE(casrl::testing::slurp(run / "learner.log").find("resumed from") != std::string::npos);
  // The restart counts travel in the learner's stats and the heartbeats: casrl monitor shows them, and so does its
  // Prometheus output.
  const bool counted = f.wait_for(
      [](const auto& s) {
        return s.learner && s.learner->restarts() == 1 && s.workers.count(1) && s.workers.count(2) &&
               s.workers.at(1).status.restarts() == 0 && s.workers.at(2).status.restarts() == 1;
      },
      30);
  REQUIRE(counted);
  auto& mon = f.start("monitor", {casrl::testing::kCliExe, "monitor", "--once", "--domain",
                                  std::to_string(kDomainBase + 19)});
  REQUIRE(mon.wait(30).has_value());
  const std::string view = f.log("monitor");
  INFO(view);
  REQUIRE(view.find("| restarts 1\n") != std::string::npos);
  const auto row = [&](const char* prefix) {
    const auto at = view.find(prefix);
    return at == std::string::npos ? std::string() : view.substr(at, view.find('\n', at + 1) - at);
  };
  REQUIRE(row("\n     2  ").find("        1  family=") != std::string::npos);
  REQUIRE(row("\n     1  ").find("        0  family=") != std::string::npos);
  const std::string prom = transport::render_prometheus(f.snapshot());
  REQUIRE(prom.find("casrl_learner_restarts_total 1\n") != std::string::npos);
  REQUIRE(prom.find("casrl_worker_restarts_total{worker=\"2\"} 1\n") != std::string::npos);
  REQUIRE(prom.find("casrl_worker_restarts_total{worker=\"1\"} 0\n") != std::string::npos);
  // Ctrl-C still ends it all cleanly, and the restart counts are reported.
  fleet.signal(SIGINT);
  const auto st = fleet.wait(90);
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));
  REQUIRE(casrl::testing::slurp(run / "fleet.log").find("fleet: restarts: learner 1, worker 1 0, worker 2 1") !=
          std::string::npos);
  REQUIRE(casrl::config::read_checkpoint(run / "checkpoint.ckpt").update() >= 4);
}

namespace {

bool has_session(const wire::LearnerStats& l, std::uint64_t session) {
  return std::find(l.lost_sessions().begin(), l.lost_sessions().end(), session) != l.lost_sessions().end();
}

}  // namespace

TEST_CASE("a worker session the learner declared lost is refused until the worker re-registers (SIGSTOP, SIGCONT)",
          "[fleet]") {
  Fleet f(kDomainBase + 20, "lost-session");
  f.start_learner();  // worker timeout 3 s
  f.start_worker(1);
  f.start_worker(2);
  REQUIRE(f.wait_for([](const auto& s) { return Fleet::version(s, 1) >= 2 && Fleet::version(s, 2) >= 2; }, 60));

  // A test publisher plays worker 900: heartbeats of session 777, then silence past the timeout, then it speaks
  // again with the same session (as a SIGCONTed or reconnected process would): refused and counted.
  const std::uint64_t net = casrl::rl::net_hash(casrl::config::compose("tiny", "", {}));
  transport::Writer<wire::TrajectoryBatch> traj(f.participant(), transport::Topic::kTrajectories);
  transport::Writer<wire::WorkerStatus> status(f.participant(), transport::Topic::kWorkerStatus);
  REQUIRE(transport::wait_until([&] { return traj.matched() >= 1 && status.matched() >= 1; }, 20));
  auto beat = [&](std::uint64_t session) {
    wire::WorkerStatus st;
    st.worker_id(900);
    st.worker_session(session);
    st.state("running");
    st.policy_version(Fleet::update(f.snapshot()));
    REQUIRE(status.write(st));
  };
  for (int i = 0; i < 4; ++i) {
    beat(777);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  REQUIRE(f.wait_for([](const auto& s) { return s.learner && has_worker(s.learner->live_workers(), 900); }, 10));
  INFO(f.all_logs());
  REQUIRE(f.wait_for([](const auto& s) { return s.learner && has_session(*s.learner, 777); }, 20));
  REQUIRE(has_worker(f.snapshot().learner->lost_workers(), 900));
  const auto before = *f.snapshot().learner;
  REQUIRE(before.lost_sessions_total() >= 1);
  beat(777);  // heard again: stays lost
  wire::TrajectoryBatch late = make_batch(900, net, Fleet::update(f.snapshot()), 5, 0);
  REQUIRE(traj.write(late));
  REQUIRE(traj.wait_acked(10));
  REQUIRE(f.wait_for([&](const auto& s) { return s.learner->dropped_lost_session() >= before.dropped_lost_session() + 5; },
                     20));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  REQUIRE(f.snapshot().learner->dropped_lost_session() == before.dropped_lost_session() + 5);
  REQUIRE(has_worker(f.snapshot().learner->lost_workers(), 900));  // its heartbeat did not revive it
  // A new session of the same worker id is welcome.
  beat(778);
  REQUIRE(f.wait_for([](const auto& s) { return has_worker(s.learner->live_workers(), 900); }, 10));
  wire::TrajectoryBatch fresh = make_batch(900, net, Fleet::update(f.snapshot()), 5, 0);
  fresh.worker_session(778);
  REQUIRE(traj.write(fresh));
  REQUIRE(traj.wait_acked(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  REQUIRE(f.snapshot().learner->dropped_lost_session() == before.dropped_lost_session() + 5);
  REQUIRE(f.log("learner").find("session 0000000000000309 is closed") != std::string::npos);  // 777
  REQUIRE(f.log("learner").find("refused 5 transitions from worker 900 session 0000000000000309") !=
          std::string::npos);

  // A real worker SIGSTOPped past the timeout is declared lost; SIGCONTed, it finds its session in the learner's
  // stats, re-registers with a new session (same process) and its new samples train the policy again.
  const auto w2 = f.snapshot().workers.at(2).status;
  const std::uint64_t old_session = w2.worker_session();
  REQUIRE(w2.sessions() == 1);
  f.proc("worker-2").signal(SIGSTOP);
  const bool declared = f.wait_for([&](const auto& s) { return has_session(*s.learner, old_session); }, 20);
  f.proc("worker-2").signal(SIGCONT);
  REQUIRE(declared);
  const bool reregistered = f.wait_for(
      [&](const auto& s) {
        auto it = s.workers.find(2);
        return it != s.workers.end() && it->second.status.worker_session() != old_session &&
               it->second.status.sessions() == 2 && has_worker(s.learner->live_workers(), 2);
      },
      30);
  REQUIRE(reregistered);
  REQUIRE(f.snapshot().workers.at(2).status.pid() == w2.pid());  // the same process, not a restart
  const std::int64_t u = Fleet::update(f.snapshot());
  const std::uint64_t sent = f.snapshot().workers.at(2).status.batches_sent();
  REQUIRE(f.wait_for(
      [&](const auto& s) {
        return Fleet::update(s) >= u + 3 && Fleet::version(s, 2) >= u + 2 && s.workers.at(2).status.batches_sent() > sent;
      },
      60));
  const auto l = *f.snapshot().learner;
  REQUIRE(l.accepted_after_lost() == 0);
  REQUIRE(has_worker(l.live_workers(), 1));
  REQUIRE(f.log("worker-2").find("re-registered as session") != std::string::npos);
  REQUIRE(f.proc("worker-2").running());
}
