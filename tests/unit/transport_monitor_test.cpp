// The fleet view: terminal text and Prometheus exposition built from a snapshot (lost workers marked).
#include <casrl.h>
#include <catch2/catch.hpp>

#include <cmath>

#include "../support/prometheus_text.h"
#include "metrics/histograms.h"
#include "transport/monitor.h"

namespace transport = casrl::transport;

namespace {

transport::FleetSnapshot sample_snapshot() {
  transport::FleetSnapshot s;
  casrl::wire::LearnerStats l;
  l.state("training");
  l.update(17);
  l.target_updates(100);
  l.samples_per_s(1834.5);
  l.received_per_s(2100);
  l.updates_per_s(1.8);
  l.update_s(0.51);
  l.queue_depth(12);
  l.memory_size(1024);
  casrl::metrics::Histogram lag(casrl::metrics::kLearnerPolicyLag);
  for (int i = 0; i < 100; ++i) lag.observe(0);
  for (int i = 0; i < 20; ++i) lag.observe(1);
  for (int i = 0; i < 3; ++i) lag.observe(2);
  l.policy_lag(lag.to_wire());
  casrl::metrics::Histogram upd(casrl::metrics::kLearnerUpdateDuration);
  for (double d : {0.4, 0.51, 0.6}) upd.observe(d);
  l.update_duration_s(upd.to_wire());
  l.dropped_stale(5);
  l.dropped_malformed(2);
  l.batches_received(40);
  l.batches_lost(1);
  l.live_workers({1});
  l.lost_workers({2});
  s.learner = l;
  transport::WorkerView w1;
  w1.status.worker_id(1);
  w1.status.state("running");
  w1.status.policy_version(17);
  w1.status.steps_per_s(2500);
  w1.status.scenario_id("family=mixed agents=2-4 mix=0.05/0.90/0.05 seed=1");
  w1.silent_s = 0.2;
  transport::WorkerView w2 = w1;
  w2.status.worker_id(2);
  w2.status.policy_version(12);
  w2.status.scenario_id("family=\"circle\"");
  w2.silent_s = 9.0;
  w2.lost = true;
  s.workers[1] = w1;
  s.workers[2] = w2;
  return s;
}

}  // namespace

TEST_CASE("the text view shows learner throughput, drops and every worker with lost ones marked", "[monitor]") {
  const std::string t = transport::render_text(sample_snapshot());
  REQUIRE(t.find("update 17/100") != std::string::npos);
  REQUIRE(t.find("2100 samples/s in, 1834 consumed") != std::string::npos);  // {:.0f} of 1834.5 rounds to even
  REQUIRE(t.find("queue 12") != std::string::npos);
  REQUIRE(t.find("batches 40 (lost 1)") != std::string::npos);
  REQUIRE(t.find("lag 0:100 1:20 2:3\n") != std::string::npos);  // up to the last non-empty bucket
  REQUIRE(t.find("dropped 7: malformed 2") != std::string::npos);
  REQUIRE(t.find("LOST") != std::string::npos);
  REQUIRE(t.find("family=mixed agents=2-4") != std::string::npos);
}

TEST_CASE("the Prometheus exposition has typed metrics, labels and escaped label values", "[monitor]") {
  const std::string p = transport::render_prometheus(sample_snapshot());
  REQUIRE(p.find("# TYPE casrl_learner_samples_per_second gauge\ncasrl_learner_samples_per_second 1834.5\n") !=
          std::string::npos);
  REQUIRE(p.find("casrl_learner_update 17\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_batches_lost_total 1\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_dropped_total{reason=\"stale\"} 5\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_policy_lag_versions_bucket{le=\"2\"} 123\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_policy_lag_versions_sum 26\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_update_duration_seconds_bucket{le=\"0.5\"} 1\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_update_duration_seconds_bucket{le=\"1\"} 3\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_update_duration_seconds_count 3\n") != std::string::npos);
  REQUIRE(p.find("casrl_worker_up{worker=\"1\"} 1\n") != std::string::npos);
  REQUIRE(p.find("casrl_worker_up{worker=\"2\"} 0\n") != std::string::npos);
  REQUIRE(p.find("casrl_worker_policy_version{worker=\"2\"} 12\n") != std::string::npos);
  REQUIRE(p.find("scenario=\"family=\\\"circle\\\"\"") != std::string::npos);  // escaped by prometheus-cpp
  // Every sample belongs to a family announced with # HELP and # TYPE, labels and values parse, and the
  // histograms are cumulative with _sum and _count.
  const auto e = casrl::testing::parse_prometheus(p);
  REQUIRE(e.type.at("casrl_learner_policy_lag_versions") == "histogram");
  REQUIRE(e.type.at("casrl_learner_update") == "counter");
  REQUIRE(e.value("casrl_worker_info", {{"worker", "2"}, {"state", "lost"}, {"scenario", "family=\"circle\""}}) == 1.0);
}

TEST_CASE("restarts by the fleet's supervisor and lost sessions appear in the text view and Prometheus",
          "[monitor]") {
  transport::FleetSnapshot s = sample_snapshot();
  s.learner->restarts(3);
  s.learner->lost_sessions_total(2);
  s.learner->dropped_lost_session(40);
  s.workers[1].status.restarts(0);
  s.workers[2].status.restarts(5);
  s.workers[2].status.sessions(2);
  const std::string t = transport::render_text(s);
  REQUIRE(t.find("| restarts 3\n") != std::string::npos);
  REQUIRE(t.find("lost-session 40") != std::string::npos);
  REQUIRE(t.find("sessions declared lost 2") != std::string::npos);
  REQUIRE(t.find("dropped 47:") != std::string::npos);
  // The worker table's restarts column: worker 2's row holds 5, worker 1's 0.
  const auto row2 = t.substr(t.find("\n     2  "));
  REQUIRE(row2.substr(0, row2.find('\n', 1)).find("        5  family=") != std::string::npos);
  const std::string p = transport::render_prometheus(s);
  REQUIRE(p.find("# TYPE casrl_learner_restarts_total counter\ncasrl_learner_restarts_total 3\n") != std::string::npos);
  REQUIRE(p.find("casrl_worker_restarts_total{worker=\"1\"} 0\n") != std::string::npos);
  REQUIRE(p.find("casrl_worker_restarts_total{worker=\"2\"} 5\n") != std::string::npos);
  REQUIRE(p.find("casrl_worker_sessions_total{worker=\"2\"} 2\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_lost_sessions_total 2\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_dropped_total{reason=\"lost_session\"} 40\n") != std::string::npos);
}

TEST_CASE("learning progress (episodes, outcome rates, fixed evaluation) shows in both views", "[monitor]") {
  transport::FleetSnapshot s = sample_snapshot();
  s.learner->episodes_total(454);
  s.learner->goal_rate(0.25);
  s.learner->collision_rate(0.125);
  s.learner->timeout_rate(0.625);
  s.learner->eval_goal_rate(std::nan(""));  // no evaluation yet
  s.workers[1].status.episodes(30);
  s.workers[1].status.goal_rate(0.5);
  const std::string t = transport::render_text(s);
  REQUIRE(t.find("episodes 454 | last update: goal 0.250 collision 0.125 timeout 0.625 | fixed eval goal -") !=
          std::string::npos);
  const std::string p = transport::render_prometheus(s);
  REQUIRE(p.find("# TYPE casrl_learner_episodes_total counter\ncasrl_learner_episodes_total 454\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_episode_outcome_rate{outcome=\"goal\"} 0.25\n") != std::string::npos);
  REQUIRE(p.find("casrl_learner_episode_outcome_rate{outcome=\"collision\"} 0.125\n") != std::string::npos);
  REQUIRE(p.find("\ncasrl_learner_eval_goal_rate ") == std::string::npos);  // no sample until there is one
  REQUIRE(p.find("casrl_worker_episodes_total{worker=\"1\"} 30\n") != std::string::npos);
  REQUIRE(p.find("casrl_worker_goal_rate{worker=\"1\"} 0.5\n") != std::string::npos);
  s.learner->eval_goal_rate(0.75);
  REQUIRE(transport::render_prometheus(s).find("casrl_learner_eval_goal_rate 0.75\n") != std::string::npos);
  REQUIRE(transport::render_text(s).find("fixed eval goal 0.750") != std::string::npos);
}

TEST_CASE("an empty snapshot renders without a learner", "[monitor]") {
  const transport::FleetSnapshot s;
  REQUIRE(transport::render_text(s).find("no stats received yet") != std::string::npos);
  REQUIRE(transport::render_prometheus(s).find("casrl_learner_up") == std::string::npos);
}

TEST_CASE("a policy server's stats appear in the text view and the Prometheus output", "[monitor]") {
  transport::FleetSnapshot s;
  transport::ServerView v;
  v.stats.server_session(0xabcULL);
  v.stats.policy_version(42);
  v.stats.version_swaps(3);
  v.stats.requests_per_s(1500);
  v.stats.mean_batch_size(3.5);
  v.stats.latency_p50_s(120e-6);
  v.stats.latency_p99_s(900e-6);
  v.stats.requests_total(777);
  v.stats.source("follow");
  v.stats.error_kinds({"ok", "neighbours_truncated", "bad_size"});
  v.stats.errors_by_kind({770, 0, 7});
  s.servers.emplace(0xabcULL, v);
  const std::string text = transport::render_text(s);
  CHECK(text.find("server    0000000000000abc") != std::string::npos);
  CHECK(text.find("v42 (3 swaps)") != std::string::npos);
  CHECK(text.find("p50 120 us p99 900 us") != std::string::npos);
  CHECK(text.find("errors: bad_size 7") != std::string::npos);
  const std::string prom = transport::render_prometheus(s);
  CHECK(prom.find("casrl_policy_server_policy_version{server=\"0000000000000abc\"} 42") != std::string::npos);
  CHECK(prom.find("casrl_policy_server_replies_total{server=\"0000000000000abc\",status=\"bad_size\"} 7") !=
        std::string::npos);
  CHECK(prom.find("casrl_policy_server_latency_p99_seconds{server=\"0000000000000abc\"} 0.0009") != std::string::npos);
  // No histogram counts in the sample (an older or a hostile sender): no histogram series, the rest stays.
  CHECK(prom.find("casrl_policy_server_request_duration_seconds") == std::string::npos);
  casrl::metrics::Histogram lat(casrl::metrics::kServerRequestDuration);
  for (double x : {100e-6, 120e-6, 900e-6}) lat.observe(x);
  casrl::metrics::Histogram batch(casrl::metrics::kServerBatchRequests);
  for (int n : {3, 4}) batch.observe(n);
  s.servers.at(0xabcULL).stats.request_duration_s(lat.to_wire());
  s.servers.at(0xabcULL).stats.batch_requests(batch.to_wire());
  const auto e = casrl::testing::parse_prometheus(transport::render_prometheus(s));
  const std::map<std::string, std::string> srv{{"server", "0000000000000abc"}};
  CHECK(e.value("casrl_policy_server_request_duration_seconds_count", srv) == 3.0);
  CHECK(e.value("casrl_policy_server_request_duration_seconds_bucket", {{"server", "0000000000000abc"}, {"le", "0.0001"}}) == 1.0);
  CHECK(e.value("casrl_policy_server_request_duration_seconds_bucket", {{"server", "0000000000000abc"}, {"le", "0.001"}}) == 3.0);
  CHECK(e.value("casrl_policy_server_batch_requests_bucket", {{"server", "0000000000000abc"}, {"le", "4"}}) == 2.0);
  CHECK(e.value("casrl_policy_server_batch_requests_sum", srv) == 7.0);
}
