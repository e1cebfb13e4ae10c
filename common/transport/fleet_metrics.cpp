#include "transport/fleet_metrics.h"

#include <fmt/format.h>

#include <cmath>
#include <utility>

namespace casrl::transport {

namespace {

void describe_learner(const wire::LearnerStats& l, bool lost, metrics::Exposition& o) {
  o.gauge("casrl_learner_up", "1 while the learner's stats keep arriving", lost ? 0 : 1);
  o.counter("casrl_learner_update", "PPO updates done (= policy version)", static_cast<double>(l.update()));
  o.gauge("casrl_learner_samples_per_second", "Transitions consumed by updates per second", l.samples_per_s());
  o.gauge("casrl_learner_received_per_second", "Transitions arriving per second (accepted or not)",
          l.received_per_s());
  o.gauge("casrl_learner_updates_per_second", "Updates per second", l.updates_per_s());
  o.gauge("casrl_learner_update_seconds", "Duration of the last update", l.update_s());
  o.histogram(metrics::kLearnerUpdateDuration, l.update_duration_s());
  o.gauge("casrl_learner_queue_depth", "Transitions received and not yet in the replay memory",
          static_cast<double>(l.queue_depth()));
  o.counter("casrl_learner_samples_total", "Transitions consumed in this learner session",
            static_cast<double>(l.samples_total()));
  o.counter("casrl_learner_batches_received_total", "Trajectory batches received",
            static_cast<double>(l.batches_received()));
  o.counter("casrl_learner_batches_lost_total", "Trajectory batches DDS did not deliver (sequence gaps)",
            static_cast<double>(l.batches_lost()));
  o.gauge("casrl_learner_policy_lag_mean", "Mean policy lag of the last update's memory", l.lag_mean());
  o.histogram(metrics::kLearnerPolicyLag, l.policy_lag());
  const std::pair<const char*, std::uint64_t> reasons[] = {
      {"malformed", l.dropped_malformed()}, {"non_finite", l.dropped_nonfinite()},
      {"wrong_net", l.dropped_wrong_net()}, {"unknown_version", l.dropped_unknown_version()},
      {"stale", l.dropped_stale()},         {"overflow", l.dropped_overflow()},
      {"lost_session", l.dropped_lost_session()}};
  for (const auto& [r, v] : reasons) {
    o.counter("casrl_learner_dropped_total", "Dropped trajectory data by reason", static_cast<double>(v),
              {{"reason", r}});
  }
  o.counter("casrl_learner_episodes_total", "Learning agents' episodes the workers reported (the run's)",
            static_cast<double>(l.episodes_total()));
  // Rates are NaN, and so have no sample, until there is one (no episode ended yet, no evaluation run yet).
  const std::pair<const char*, double> rates[] = {
      {"goal", l.goal_rate()}, {"collision", l.collision_rate()}, {"timeout", l.timeout_rate()}};
  for (const auto& [k, v] : rates) {
    o.gauge("casrl_learner_episode_outcome_rate", "Share of the last update's episodes by outcome", v,
            {{"outcome", k}});
  }
  o.gauge("casrl_learner_eval_goal_rate", "Goal rate of the last fixed evaluation (eval_every updates)",
          l.eval_goal_rate());
  o.gauge("casrl_learner_live_workers", "Workers with a recent heartbeat (learner's view)",
          static_cast<double>(l.live_workers().size()));
  o.gauge("casrl_learner_lost_workers", "Workers whose heartbeat stopped (learner's view)",
          static_cast<double>(l.lost_workers().size()));
  o.counter("casrl_learner_lost_sessions_total", "Worker sessions this learner session declared lost",
            static_cast<double>(l.lost_sessions_total()));
  o.counter("casrl_learner_restarts_total", "Times the fleet's supervisor restarted the learner",
            static_cast<double>(l.restarts()));
}

void describe_worker(std::uint32_t id, const WorkerView& w, metrics::Exposition& o) {
  const metrics::Labels worker{{"worker", std::to_string(id)}};
  const wire::WorkerStatus& st = w.status;
  o.gauge("casrl_worker_up", "1 while the worker's heartbeat keeps arriving", w.lost ? 0 : 1, worker);
  o.gauge("casrl_worker_policy_version", "Policy version the worker acts with",
          static_cast<double>(st.policy_version()), worker);
  o.gauge("casrl_worker_steps_per_second", "Learning-agent decisions per second", w.lost ? 0.0 : st.steps_per_s(),
          worker);
  o.counter("casrl_worker_restarts_total", "Times the fleet's supervisor restarted the worker",
            static_cast<double>(st.restarts()), worker);
  o.counter("casrl_worker_sessions_total", "Sessions the worker process started (re-registrations + 1)",
            static_cast<double>(st.sessions()), worker);
  o.counter("casrl_worker_episodes_total", "Learning agents' episodes the worker finished",
            static_cast<double>(st.episodes()), worker);
  o.gauge("casrl_worker_goal_rate", "Goal rate of the worker's episodes in its last heartbeat window", st.goal_rate(),
          worker);
  o.gauge("casrl_worker_heartbeat_age_seconds", "Seconds since the worker's last heartbeat", w.silent_s, worker);
  o.gauge("casrl_worker_info", "Worker scenario and state as labels", 1,
          {{"worker", std::to_string(id)}, {"state", w.lost ? "lost" : st.state()}, {"scenario", st.scenario_id()}});
}

void describe_server(std::uint64_t id, const ServerView& v, metrics::Exposition& o) {
  const std::string hex = fmt::format("{:016x}", id);
  const metrics::Labels server{{"server", hex}};
  const wire::PolicyServerStats& p = v.stats;
  o.gauge("casrl_policy_server_up", "1 while the policy server's stats keep arriving", v.lost ? 0 : 1, server);
  o.gauge("casrl_policy_server_policy_version", "Policy version being served",
          static_cast<double>(p.policy_version()), server);
  o.gauge("casrl_policy_server_requests_per_second", "Requests answered per second", p.requests_per_s(), server);
  o.gauge("casrl_policy_server_batch_size", "Mean requests per forward pass (last window)", p.mean_batch_size(),
          server);
  o.histogram(metrics::kServerBatchRequests, p.batch_requests(), server);
  o.gauge("casrl_policy_server_latency_p50_seconds", "Server-side latency, median (last window)", p.latency_p50_s(),
          server);
  o.gauge("casrl_policy_server_latency_p99_seconds", "Server-side latency, 99th percentile (last window)",
          p.latency_p99_s(), server);
  o.histogram(metrics::kServerRequestDuration, p.request_duration_s(), server);
  o.counter("casrl_policy_server_requests_total", "Requests received", static_cast<double>(p.requests_total()),
            server);
  for (std::size_t k = 0; k < p.errors_by_kind().size() && k < p.error_kinds().size(); ++k) {
    o.counter("casrl_policy_server_replies_total", "Replies by status (ok, neighbours_truncated, refusals)",
              static_cast<double>(p.errors_by_kind()[k]), {{"server", hex}, {"status", p.error_kinds()[k]}});
  }
}

}  // namespace

void describe_fleet(const FleetSnapshot& s, metrics::Exposition& out) {
  if (s.learner) describe_learner(*s.learner, s.learner_lost, out);
  for (const auto& [id, w] : s.workers) describe_worker(id, w, out);
  for (const auto& [id, v] : s.servers) describe_server(id, v, out);
}

std::string render_prometheus(const FleetSnapshot& s) {
  metrics::Exposition e;
  describe_fleet(s, e);
  return e.text();
}

}  // namespace casrl::transport
