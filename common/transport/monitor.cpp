#include "transport/monitor.h"

#include "metrics/histograms.h"

#include <cmath>

#include <fmt/format.h>

#include <numeric>

namespace casrl::transport {

FleetObserver::FleetObserver(Participant& p, double lost_after_s) : lost_after_s_(lost_after_s) {
  stats_reader_ = std::make_unique<Reader<wire::LearnerStats>>(p, Topic::kLearnerStats, [this](wire::LearnerStats& s) {
    std::lock_guard<std::mutex> lock(mu_);
    learner_ = s;
    learner_seen_ = Clock::now();
  });
  status_reader_ = std::make_unique<Reader<wire::WorkerStatus>>(p, Topic::kWorkerStatus, [this](wire::WorkerStatus& s) {
    std::lock_guard<std::mutex> lock(mu_);
    workers_[s.worker_id()] = {s, Clock::now()};
  });
  server_reader_ = std::make_unique<Reader<wire::PolicyServerStats>>(
      p, Topic::kPolicyServerStats, [this](wire::PolicyServerStats& s) {
        std::lock_guard<std::mutex> lock(mu_);
        servers_[s.server_session()] = {s, Clock::now()};
      });
}

FleetObserver::~FleetObserver() {
  server_reader_.reset();
  status_reader_.reset();
  stats_reader_.reset();
}

int FleetObserver::matched_learners() const { return stats_reader_->matched(); }

FleetSnapshot FleetObserver::snapshot() const {
  FleetSnapshot out;
  const auto now = Clock::now();
  std::lock_guard<std::mutex> lock(mu_);
  out.learner = learner_;
  if (learner_) {
    out.learner_silent_s = std::chrono::duration<double>(now - learner_seen_).count();
    out.learner_lost = out.learner_silent_s > lost_after_s_;
  }
  for (const auto& [id, sw] : workers_) {
    WorkerView v;
    v.status = sw.first;
    v.silent_s = std::chrono::duration<double>(now - sw.second).count();
    v.lost = v.silent_s > lost_after_s_;
    out.workers.emplace(id, std::move(v));
  }
  for (const auto& [id, sv] : servers_) {
    ServerView v;
    v.stats = sv.first;
    v.silent_s = std::chrono::duration<double>(now - sv.second).count();
    v.lost = v.silent_s > lost_after_s_;
    out.servers.emplace(id, std::move(v));
  }
  return out;
}

namespace {
// "0:100 1:20 2:3 9-12:1 65+:0": accepted transitions per policy-lag bucket, up to the last non-empty one.
std::string lag_buckets(const wire::HistogramCounts& h) {
  const auto bounds = metrics::kLearnerPolicyLag.bounds;
  if (h.counts().size() != bounds.size() + 1) return "-";
  std::size_t last = 0;
  for (std::size_t i = 0; i < h.counts().size(); ++i) {
    if (h.counts()[i] > 0) last = i;
  }
  std::string o;
  for (std::size_t i = 0; i <= last; ++i) {
    const double lo = i == 0 ? bounds[0] : bounds[i - 1] + 1;  // lags are integers
    const std::string name = i == bounds.size() ? fmt::format("{}+", lo)
                             : lo == bounds[i]  ? fmt::format("{}", lo)
                                                : fmt::format("{}-{}", lo, bounds[i]);
    o += fmt::format("{}{}:{}", i ? " " : "", name, h.counts()[i]);
  }
  return o;
}

std::uint64_t total_dropped(const wire::LearnerStats& l) {
  return l.dropped_malformed() + l.dropped_nonfinite() + l.dropped_wrong_net() + l.dropped_unknown_version() +
         l.dropped_stale() + l.dropped_overflow() + l.dropped_lost_session();
}
}  // namespace

std::string render_text(const FleetSnapshot& s) {
  std::string o;
  if (!s.learner) {
    o += "learner   (no stats received yet)\n";
  } else {
    const wire::LearnerStats& l = *s.learner;
    const std::string target = l.target_updates() > 0 ? fmt::format("/{}", l.target_updates()) : std::string();
    o += fmt::format("learner   {}{} | update {}{} | {:.0f} samples/s in, {:.0f} consumed | {:.2f} updates/s | "
                     "update {:.3f} s | wall {:.0f} s | restarts {}\n",
                     l.state(), s.learner_lost ? fmt::format(" (LOST, silent {:.0f} s)", s.learner_silent_s) : "",
                     l.update(), target, l.received_per_s(), l.samples_per_s(), l.updates_per_s(), l.update_s(),
                     l.wall_s(), l.restarts());
    const std::string hist = lag_buckets(l.policy_lag());
    o += fmt::format("          queue {} | memory {}/{} | batches {} (lost {}) | lag mean {:.2f} max {} (bound {}) | "
                     "lag {}\n",
                     l.queue_depth(), l.memory_fill(), l.memory_size(), l.batches_received(), l.batches_lost(),
                     l.lag_mean(), l.lag_max(), l.max_policy_lag(), hist);
    o += fmt::format("          dropped {}: malformed {} non-finite {} wrong-net {} unknown-version {} stale {} "
                     "overflow {} lost-session {} | matched writers {} | sessions declared lost {}\n",
                     total_dropped(l), l.dropped_malformed(), l.dropped_nonfinite(), l.dropped_wrong_net(),
                     l.dropped_unknown_version(), l.dropped_stale(), l.dropped_overflow(), l.dropped_lost_session(),
                     l.matched_workers(), l.lost_sessions_total());
    auto rate = [](double v) { return std::isnan(v) ? std::string("-") : fmt::format("{:.3f}", v); };
    o += fmt::format("          episodes {} | last update: goal {} collision {} timeout {} | fixed eval goal {}\n",
                     l.episodes_total(), rate(l.goal_rate()), rate(l.collision_rate()), rate(l.timeout_rate()),
                     rate(l.eval_goal_rate()));
  }
  o += fmt::format("{:>6}  {:<20} {:>8} {:>10} {:>8} {:>9} {:>8} {:>8}  {}\n", "worker", "state", "version",
                   "steps/s", "batches", "goal", "last hb", "restarts", "scenario");
  for (const auto& [id, w] : s.workers) {
    const wire::WorkerStatus& st = w.status;
    o += fmt::format("{:>6}  {:<20} {:>8} {:>10.0f} {:>8} {:>9.3f} {:>7.1f}s {:>8}  {}\n", id,
                     w.lost ? std::string("LOST") : st.state(), st.policy_version(), w.lost ? 0.0 : st.steps_per_s(),
                     st.batches_sent(), st.goal_rate(), w.silent_s, st.restarts(), st.scenario_id());
  }
  if (s.workers.empty()) o += "        (no worker heartbeats yet)\n";
  for (const auto& [id, v] : s.servers) {
    const wire::PolicyServerStats& p = v.stats;
    std::string errs;
    for (std::size_t k = 1; k < p.errors_by_kind().size() && k < p.error_kinds().size(); ++k) {
      if (p.errors_by_kind()[k] > 0) errs += fmt::format(" {} {}", p.error_kinds()[k], p.errors_by_kind()[k]);
    }
    o += fmt::format("server    {:016x}{} | v{} ({} swaps) | {:.0f} req/s | batch {:.1f} | latency p50 {:.0f} us p99 "
                     "{:.0f} us | {} requests | errors:{} | {}\n",
                     id, v.lost ? fmt::format(" (LOST, silent {:.0f} s)", v.silent_s) : "", p.policy_version(),
                     p.version_swaps(), p.requests_per_s(), p.mean_batch_size(), 1e6 * p.latency_p50_s(),
                     1e6 * p.latency_p99_s(), p.requests_total(), errs.empty() ? " none" : errs, p.source());
  }
  return o;
}

}  // namespace casrl::transport

namespace casrl::transport {

FleetSnapshot settled_snapshot(const FleetObserver& observer, double learner_timeout_s, double workers_timeout_s,
                               const std::atomic<bool>* stop) {
  wait_until([&] { return observer.snapshot().learner.has_value(); }, learner_timeout_s, stop);
  wait_until(
      [&] {
        const auto s = observer.snapshot();
        if (!s.learner) return true;
        for (std::uint32_t id : s.learner->live_workers()) {
          if (s.workers.count(id) == 0) return false;
        }
        return true;
      },
      workers_timeout_s, stop);
  return observer.snapshot();
}

}  // namespace casrl::transport
