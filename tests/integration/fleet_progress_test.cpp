// Learning progress from a fleet, not only throughput: a fleet run's learner_log.csv and checkpoint carry the
// workers' episode outcomes and the fixed evaluation, `casrl plot` draws the run, and the learner, worker and
// policy-server processes serve their own numbers with --metrics (scraped here).
#include <casrl.h>
#include <catch2/catch.hpp>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>

#include "../support/fleet.h"
#include "../support/policy_server.h"
#include "../support/prometheus_text.h"
#include "config/checkpoint.h"
#include "config/train_log.h"

using casrl::testing::Fleet;
namespace fs = std::filesystem;

namespace {

// CASRL_TEST_DOMAIN_BASE moves the block (fleet_test.cpp holds + 0..19; + 21..24 are these).
const int kDomainBase = casrl::testing::domain_base();


using casrl::testing::parse_prometheus;
using casrl::testing::scrape;

// The value of the first sample line starting with `series` ("name" or "name{labels}"), NaN when absent.
double sample(const std::string& body, const std::string& series) {
  std::size_t pos = 0;
  while ((pos = body.find(series + " ", pos)) != std::string::npos) {
    if (pos == 0 || body[pos - 1] == '\n') return std::strtod(body.c_str() + pos + series.size() + 1, nullptr);
    pos += series.size();
  }
  return std::nan("");
}

}  // namespace

TEST_CASE("a fleet run logs episode outcomes and the fixed evaluation, checkpoints them, and casrl plot draws it",
          "[fleet]") {
  const int domain = kDomainBase + 21;
  Fleet f(domain, "fleet-progress");
  const auto run = f.dir() / "fleet-run";
  auto& fleet = f.start("fleet", {casrl::testing::kCliExe, "fleet", "up", "--workers", "2", "--preset", "tiny",
                                  "--updates", "30", "--set", "ppo.memory_size=1024", "--set", "eval_episodes=2",
                                  "--set", "eval_every=5", "--run-dir", run.string(), "--domain",
                                  std::to_string(domain)});
  const auto st = fleet.wait(180);
  INFO(f.all_logs() << "\n----- learner.log\n" << casrl::testing::tail(casrl::testing::slurp(run / "learner.log")));
  REQUIRE(st.has_value());
  REQUIRE(casrl::exited_ok(*st));

  // The log: one row per update, the writer's column list.
  const casrl::config::TrainLog log = casrl::config::read_train_log(run / "learner_log.csv");
  REQUIRE(log.columns == casrl::config::learner_log_columns());
  REQUIRE(log.rows.size() == 30);
  const auto col = [&](const char* name) {
    const int c = log.column(name);
    REQUIRE(c >= 0);
    return static_cast<std::size_t>(c);
  };
  const std::size_t upd = col("update"), eps = col("episodes"), goal = col("goal_rate"), coll = col("collision_rate"),
                    tout = col("timeout_rate"), reward = col("mean_reward"), eval_goal = col("eval_goal_rate"),
                    eval_reward = col("eval_reward");
  double episodes = 0;
  int rows_with_outcomes = 0;
  for (const auto& row : log.rows) {
    episodes += row[eps];
    if (row[eps] > 0) {
      ++rows_with_outcomes;
      // Every episode has exactly one outcome.
      REQUIRE(row[goal] + row[coll] + row[tout] == Approx(1.0).margin(1e-3));
      REQUIRE(std::isfinite(row[reward]));
    } else {
      REQUIRE(std::isnan(row[goal]));  // no episode ended: missing, not 0
    }
    // The fixed evaluation every eval_every = 5 updates, and only then.
    const auto u = static_cast<std::int64_t>(row[upd]);
    INFO("update " << u);
    REQUIRE(std::isnan(row[eval_goal]) == (u % 5 != 0));
    if (u % 5 == 0) {
      REQUIRE(row[eval_goal] >= 0.0);
      REQUIRE(row[eval_goal] <= 1.0);
      REQUIRE(std::isfinite(row[eval_reward]));
    }
  }
  REQUIRE(episodes > 0);
  REQUIRE(rows_with_outcomes >= 5);

  // The checkpoint's stats hold the same episodes, each with one outcome.
  const casrl::config::Checkpoint ck = casrl::config::read_checkpoint(run / "checkpoint.ckpt");
  REQUIRE(ck.update() == 30);
  REQUIRE(static_cast<double>(ck.stats().episodes()) == episodes);
  REQUIRE(ck.stats().goals() + ck.stats().collisions() + ck.stats().timeouts() == ck.stats().episodes());

  // casrl plot draws the fleet run (no train_log.csv there) with the outcome and evaluation series.
  auto& plot = f.start("plot", {casrl::testing::kCliExe, "plot", run.string()});
  const auto pst = plot.wait(60);
  INFO(f.log("plot"));
  REQUIRE(pst.has_value());
  REQUIRE(casrl::exited_ok(*pst));
  const std::string svg = casrl::testing::slurp(run / "training_curves.svg");
  REQUIRE(svg.rfind("<svg", 0) == 0);
  for (const char* panel : {"goal_rate", "collision_rate", "timeout_rate", "mean_reward", "eval_goal_rate",
                            "eval_reward", "samples_per_s", "policy_loss"}) {
    INFO(panel);
    REQUIRE(svg.find(std::string("id=\"panel-") + panel + "\"") != std::string::npos);
  }
  REQUIRE(svg.find("(30 updates)") != std::string::npos);
}

TEST_CASE("casrl plot names both logs when a run folder has neither", "[fleet]") {
  Fleet f(kDomainBase + 21, "plot-empty");
  fs::create_directories(f.run_dir());
  auto& plot = f.start("plot", {casrl::testing::kCliExe, "plot", f.run_dir().string()});
  const auto st = plot.wait(30);
  REQUIRE(st.has_value());
  REQUIRE_FALSE(casrl::exited_ok(*st));
  REQUIRE(f.log("plot").find("no train_log.csv (casrl train) or learner_log.csv (fleet learner)") != std::string::npos);
}

TEST_CASE("the learner and a worker serve their own numbers with --metrics", "[fleet]") {
  const int domain = kDomainBase + 22;
  Fleet f(domain, "metrics", {"eval_episodes=1", "eval_every=2"});
  // Another process may take a free port before ours binds it: then the process refuses it (exit 2), and we retry.
  int lport = -1, wport = -1;
  for (int attempt = 0; attempt < 5; ++attempt) {
    lport = casrl::testing::free_loopback_port();
    auto& l = f.start_learner({"--metrics", "127.0.0.1:" + std::to_string(lport)});
    REQUIRE(casrl::transport::wait_until(
        [&] { return f.log("learner").find("Prometheus metrics on") != std::string::npos || !l.running(); }, 30));
    if (l.running()) break;
  }
  for (int attempt = 0; attempt < 5; ++attempt) {
    wport = casrl::testing::free_loopback_port();
    auto& w = f.start_worker(1, {"--metrics", "127.0.0.1:" + std::to_string(wport)});
    REQUIRE(casrl::transport::wait_until(
        [&] { return f.log("worker-1").find("Prometheus metrics on") != std::string::npos || !w.running(); }, 30));
    if (w.running()) break;
  }
  REQUIRE(f.proc("learner").running());
  REQUIRE(f.proc("worker-1").running());

  std::string lbody, wbody;
  const bool served = f.wait_for(
      [&](const auto&) {
        lbody = scrape(lport);
        wbody = scrape(wport);
        return sample(lbody, "casrl_learner_update") >= 4 && sample(lbody, "casrl_learner_episodes_total") > 0 &&
               sample(lbody, "casrl_learner_update_duration_seconds_count") >= 4 &&
               sample(lbody, "casrl_learner_eval_goal_rate") >= 0 &&
               sample(wbody, "casrl_worker_episodes_total{worker=\"1\"}") > 0;
      },
      90);
  INFO(f.all_logs() << "\n----- learner metrics\n" << lbody << "\n----- worker metrics\n" << wbody);
  REQUIRE(served);
  // The learner's endpoint: its own numbers (no worker series), the monitor's names and types.
  REQUIRE(lbody.find("# TYPE casrl_learner_samples_per_second gauge") != std::string::npos);
  REQUIRE(sample(lbody, "casrl_learner_up") == 1);
  REQUIRE(sample(lbody, "casrl_learner_dropped_total{reason=\"malformed\"}") == 0);
  REQUIRE(lbody.find("casrl_learner_episode_outcome_rate{outcome=\"goal\"}") != std::string::npos);
  REQUIRE(lbody.find("casrl_worker_up{") == std::string::npos);
  // Both parse as Prometheus text, and the learner's histograms hold this run's updates and transitions.
  const auto lp = parse_prometheus(lbody);
  const auto wp = parse_prometheus(wbody);
  REQUIRE(lp.type.at("casrl_learner_update_duration_seconds") == "histogram");
  const double updates = *lp.value("casrl_learner_update_duration_seconds_count");
  REQUIRE(updates >= 4);
  REQUIRE(updates <= *lp.value("casrl_learner_update"));
  REQUIRE(*lp.value("casrl_learner_update_duration_seconds_sum") > 0);
  REQUIRE(*lp.value("casrl_learner_update_duration_seconds_bucket", {{"le", "0.01"}}) <= updates);
  REQUIRE(lp.value("casrl_learner_update_duration_seconds_bucket", {{"le", "+Inf"}}) == updates);
  REQUIRE(lp.type.at("casrl_learner_policy_lag_versions") == "histogram");
  const double accepted = *lp.value("casrl_learner_policy_lag_versions_count");
  REQUIRE(accepted >= *lp.value("casrl_learner_samples_total"));  // every consumed transition was accepted first
  REQUIRE(accepted > 0);
  REQUIRE(lp.value("casrl_learner_policy_lag_versions_bucket", {{"le", "4"}}) == accepted);  // --max-policy-lag 4
  REQUIRE(*lp.value("casrl_learner_policy_lag_versions_sum") >= 0);
  REQUIRE(wp.value("casrl_worker_episodes_total", {{"worker", "1"}}) > 0.0);
  // The worker's endpoint: only itself.
  REQUIRE(sample(wbody, "casrl_worker_up{worker=\"1\"}") == 1);
  REQUIRE(sample(wbody, "casrl_worker_policy_version{worker=\"1\"}") >= 1);
  REQUIRE(wbody.find("casrl_learner_update") == std::string::npos);

  // A port in use is refused with a message naming it (exit 2), before the process joins any fleet.
  auto& second = f.start("learner-b", {casrl::testing::kLearnerExe, "--run-dir", (f.dir() / "run-b").string(),
                                       "--preset", "tiny", "--domain", std::to_string(kDomainBase + 23),
                                       "--no-progress", "--metrics", "127.0.0.1:" + std::to_string(lport)});
  const auto st2 = second.wait(30);
  REQUIRE(st2.has_value());
  REQUIRE(WEXITSTATUS(*st2) == 2);
  REQUIRE(f.log("learner-b").find("cannot listen on 127.0.0.1:" + std::to_string(lport)) != std::string::npos);
  // A malformed --metrics is a usage error naming the option, the value and what is wrong with it.
  const std::pair<std::string, std::string> bad_values[] = {
      {"localhost:http", "--metrics localhost:http: port 'http' is not a number in [1, 65535]"},
      {"70000", "--metrics 70000: port '70000' is not a number in [1, 65535]"},
      {"300.1.2.3:9464", "--metrics 300.1.2.3:9464: address '300.1.2.3' is not an IPv4 address"},
      {"192.0.2.1:9464", "--metrics 192.0.2.1:9464: cannot listen on 192.0.2.1:9464 (not an address of this host)"}};
  int k = 0;
  for (const auto& [value, message] : bad_values) {
    const std::string name = "worker-bad-" + std::to_string(k++);
    auto& bad = f.start(name, {casrl::testing::kWorkerExe, "--id", "7", "--preset", "tiny", "--domain",
                               std::to_string(kDomainBase + 23), "--metrics", value});
    const auto st3 = bad.wait(30);
    INFO(f.log(name));
    REQUIRE(st3.has_value());
    REQUIRE(WEXITSTATUS(*st3) == 2);
    REQUIRE(f.log(name).find(message) != std::string::npos);
  }
  // SIGTERM still ends both cleanly with their endpoints' threads running (the learner checkpoints first), and
  // the ports are closed afterwards.
  for (const char* name : {"worker-1", "learner"}) {
    f.proc(name).signal(SIGTERM);
    const auto st = f.proc(name).wait(60);
    INFO(name);
    REQUIRE(st.has_value());
    REQUIRE(casrl::exited_ok(*st));
  }
  REQUIRE(casrl::testing::http_get(lport, "/metrics", 1.0).status == 0);
  REQUIRE(casrl::testing::http_get(wport, "/metrics", 1.0).status == 0);
}

TEST_CASE("the policy server serves its own numbers with --metrics", "[fleet]") {
  const int domain = kDomainBase + 24;
  Fleet f(domain, "server-metrics");
  // A tiny checkpoint to serve.
  auto& train = f.start("train", {casrl::testing::kCliExe, "train", "--preset", "tiny", "--updates", "1", "--run-dir",
                                  (f.dir() / "model").string()});
  const auto tst = train.wait(120);
  INFO(f.all_logs());
  REQUIRE(tst.has_value());
  REQUIRE(casrl::exited_ok(*tst));
  const std::string server_exe = casrl::testing::kBin + "/policy_server/casrl-policy-server";
  int port = -1;
  for (int attempt = 0; attempt < 5; ++attempt) {
    port = casrl::testing::free_loopback_port();
    auto& s = f.start("server", {server_exe, "--domain", std::to_string(domain), "--checkpoint",
                                 (f.dir() / "model" / "checkpoint.ckpt").string(), "--metrics",
                                 "127.0.0.1:" + std::to_string(port)});
    REQUIRE(casrl::transport::wait_until(
        [&] { return f.log("server").find("Prometheus metrics on") != std::string::npos || !s.running(); }, 30));
    if (s.running()) break;
  }
  // Robots ask: 40 rounds of the 4 circle agents' states, each answered.
  casrl::testing::ActClient client(f.participant(), casrl::transport::Service::kAct);
  REQUIRE(client.wait_for_server(30));
  const auto states = casrl::testing::circle_states(2);
  int answered = 0;
  std::string refusal;
  for (int round = 0; round < 40; ++round) {
    for (std::size_t i = 0; i < states.size(); ++i) {
      casrl::testing::ActRequest rq;
      casrl::policy::to_wire(states[i], static_cast<std::uint32_t>(i), "", rq);
      casrl::testing::ActReply rep;
      if (!client.call(rq, rep, 10.0)) continue;
      if (casrl::policy::refused(static_cast<casrl::policy::Status>(rep.error_code()))) {
        refusal = rep.error_message();
      } else {
        ++answered;
      }
    }
  }
  INFO("refusal: " << refusal);
  REQUIRE(answered == 160);
  std::string body;
  const bool served = casrl::transport::wait_until(
      [&] {
        body = scrape(port);
        return body.find("casrl_policy_server_policy_version{server=\"") != std::string::npos &&
               body.find("casrl_policy_server_requests_total{server=\"") != std::string::npos &&
               std::strtod(body.c_str() + body.find("} ", body.find("casrl_policy_server_requests_total{")) + 2,
                           nullptr) >= 160;
      },
      30);
  INFO(f.all_logs() << "\n----- metrics\n" << body);
  REQUIRE(served);
  // Its request latency and batch sizes as histograms over every request answered.
  const auto p = parse_prometheus(body);
  REQUIRE(p.type.at("casrl_policy_server_request_duration_seconds") == "histogram");
  REQUIRE(p.type.at("casrl_policy_server_batch_requests") == "histogram");
  const double requests = *p.value("casrl_policy_server_request_duration_seconds_count");
  REQUIRE(requests >= 160);
  REQUIRE(*p.value("casrl_policy_server_request_duration_seconds_sum") > 0);
  REQUIRE(*p.value("casrl_policy_server_request_duration_seconds_bucket", {{"le", "1"}}) >= 160);  // under 1 s
  REQUIRE(*p.value("casrl_policy_server_request_duration_seconds_bucket", {{"le", "2.5e-05"}}) < requests);
  const double forwards = *p.value("casrl_policy_server_batch_requests_count");
  REQUIRE(forwards >= 1);
  REQUIRE(forwards <= requests);
  REQUIRE(p.value("casrl_policy_server_batch_requests_sum") == requests);  // every valid request in one forward
  REQUIRE(body.find("# TYPE casrl_policy_server_requests_per_second gauge") != std::string::npos);
  const auto at = body.find("casrl_policy_server_policy_version{server=\"");
  REQUIRE(std::strtod(body.c_str() + body.find("} ", at) + 2, nullptr) == 1);  // the checkpoint's update
  REQUIRE(body.find("casrl_learner_update") == std::string::npos);
}
