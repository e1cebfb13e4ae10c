#include "learner_service.h"

#include <casrl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <stop_token>
#include <thread>

#include "config/checkpoint.h"
#include "config/config.h"
#include "config/train_log.h"
#include "core/teardown_deadline.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/progress.h"
#include "metrics/histograms.h"
#include "metrics/metrics_server.h"
#include "rl/checkpoint_catalogue.h"
#include "rl/learner_core.h"
#include "rl/log_columns.h"
#include "rl/session.h"
#include "rl/trainer.h"
#include "sim/action.h"
#include "transport/channels.h"
#include "transport/checkpoint_service.h"
#include "transport/codec.h"
#include "transport/dds.h"
#include "transport/fleet_metrics.h"
#include "transport/monitor.h"

namespace casrl::learner {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

constexpr std::int64_t kOpenEnded = std::numeric_limits<std::int64_t>::max();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::uint64_t random_session() {
  std::random_device rd;
  return (static_cast<std::uint64_t>(rd()) << 32) ^ rd() ^ static_cast<std::uint64_t>(transport::monotonic_ns());
}

// What the intake has rejected so far (wire::LearnerStats fields and learner_log.csv columns).
struct Drops {
  std::uint64_t malformed = 0, nonfinite = 0, wrong_net = 0, unknown_version = 0, stale = 0, overflow = 0;
  std::uint64_t lost_session = 0;  // transitions from a worker session declared lost
  std::uint64_t total() const {
    return malformed + nonfinite + wrong_net + unknown_version + stale + overflow + lost_session;
  }
};

// Step 1, intake: trajectory batches and heartbeats arrive on DDS threads, are validated (sizes, finite values,
// architecture, known version, policy lag) and queued (bounded: overflow drops the oldest). Everything here is
// shared with the DDS threads and the stats thread, under one mutex.
class Intake {
 public:
  Intake(std::size_t queue_cap, int max_lag, std::uint64_t net_hash, std::int64_t published_version)
      : queue_cap_(queue_cap), max_lag_(max_lag), published_version_(published_version) {
    limits_.net_hash = net_hash;
    limits_.num_actions = sim::kNumActions;
  }

  // DDS thread: one trajectory batch.
  void batch(wire::TrajectoryBatch& b) {
    transport::DecodeResult r = transport::decode_batch(b, limits_);
    std::lock_guard<std::mutex> lock(mu_);
    ++batches_;
    if (lost_sessions_.count(b.worker_session()) != 0) {
      // A session declared lost (e.g. a SIGSTOPped worker, SIGCONTed; a network cut) never delivers again: its
      // worker re-registers with a new session when it sees its session in the stats' lost_sessions.
      std::size_t n = 0;
      for (const rl::Segment& seg : r.segments) n += seg.steps.size();
      transitions_ += n;
      drops_.lost_session += n;
      const std::int64_t now = transport::monotonic_ns();
      if (now - last_log_ns_ > 1000000000LL) {
        last_log_ns_ = now;
        spdlog::warn("refused {} transitions from worker {} session {:016x}: that session was declared lost",
                     n, b.worker_id(), b.worker_session());
      }
      return;
    }
    // Sequence gaps per worker session: batches DDS did not deliver (KEEP_LAST history overwritten).
    auto [it, fresh] = next_seq_.emplace(b.worker_session(), b.seq() + 1);
    if (!fresh) {
      if (b.seq() >= it->second) batches_lost_ += b.seq() - it->second;
      it->second = std::max(it->second, b.seq() + 1);
    }
    if (r.reject != transport::Reject::kNone) {
      switch (r.reject) {
        case transport::Reject::kMalformed: ++drops_.malformed; break;
        case transport::Reject::kNonFinite: ++drops_.nonfinite; break;
        case transport::Reject::kWrongNet: ++drops_.wrong_net; break;
        case transport::Reject::kNone: break;
      }
      const std::int64_t now = transport::monotonic_ns();
      if (now - last_log_ns_ > 1000000000LL) {  // rate limit of rejection warnings
        last_log_ns_ = now;
        spdlog::warn("dropped a {} trajectory batch from worker {} (seq {}): {}", transport::to_string(r.reject),
                     b.worker_id(), b.seq(), r.detail);
      }
      return;
    }
    outcomes_.add(r.outcomes);  // episodes' outcomes count even when their transitions arrive too late
    for (rl::Segment& seg : r.segments) {
      for (rl::Transition& t : seg.steps) {
        ++transitions_;
        if (t.policy_version > published_version_) {
          ++drops_.unknown_version;  // from a version this learner session never published (e.g. before a restart)
          continue;
        }
        const std::int64_t lag = published_version_ - t.policy_version;
        if (lag > max_lag_) {
          ++drops_.stale;
          continue;
        }
        lag_hist_.observe(static_cast<double>(lag));
        if (queue_.size() >= queue_cap_) {
          queue_.pop_front();
          ++drops_.overflow;
        }
        queue_.push_back(std::move(t));
        // Ledger kept apart from the refusal above: what a session delivered after it was declared lost.
        if (lost_sessions_.count(b.worker_session()) != 0) ++accepted_after_lost_;
      }
    }
    cv_.notify_one();
  }

  // DDS thread: one worker heartbeat.
  void heartbeat(const wire::WorkerStatus& s) {
    std::lock_guard<std::mutex> lock(mu_);
    Seen& w = workers_[s.worker_id()];
    if (lost_sessions_.count(s.worker_session()) != 0) {
      // The lost session speaks again (SIGCONT, link up): it stays lost until its worker re-registers.
      if (!w.lost_session_heard) {
        w.lost_session_heard = true;
        spdlog::info("worker {} session {:016x} is heard again after being declared lost; its samples are refused "
                     "until it starts a new session", s.worker_id(), s.worker_session());
      }
      return;
    }
    if (w.lost) {
      spdlog::info("worker {} is back (session {:016x}{}, policy v{}, {})", s.worker_id(), s.worker_session(),
                   s.worker_session() != w.session ? ", a new one" : "", s.policy_version(), s.scenario_id());
    }
    w.last = Clock::now();
    w.version = s.policy_version();
    w.session = s.worker_session();
    w.lost = false;
    w.lost_session_heard = false;
  }

  // Update loop: waits up to `wait` for queued transitions and moves them into `memory` until it is full. The lag
  // bound holds at update time too: samples that waited through updates may have aged past it.
  void drain_into(rl::ReplayMemory& memory, std::int64_t update, std::chrono::milliseconds wait) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_for(lock, wait, [&] { return !queue_.empty(); });
    while (!queue_.empty() && !memory.full()) {
      if (update - queue_.front().policy_version > max_lag_) {
        ++drops_.stale;
      } else {
        memory.push(std::move(queue_.front()));
      }
      queue_.pop_front();
    }
  }

  // Update loop: the outcomes of the episodes reported since the previous call.
  rl::EpisodeStats take_outcomes() {
    std::lock_guard<std::mutex> lock(mu_);
    rl::EpisodeStats out = outcomes_;
    outcomes_ = rl::EpisodeStats{};
    return out;
  }

  void set_published(std::int64_t version) {
    std::lock_guard<std::mutex> lock(mu_);
    published_version_ = version;
  }
  std::size_t queued() const {
    std::lock_guard<std::mutex> lock(mu_);
    return queue_.size();
  }

  struct Snapshot {
    std::size_t queued = 0, live = 0;
    Drops drops;
  };
  Snapshot snapshot() const {
    std::lock_guard<std::mutex> lock(mu_);
    Snapshot s;
    s.queued = queue_.size();
    s.drops = drops_;
    for (const auto& kv : workers_) s.live += kv.second.lost ? 0 : 1;
    return s;
  }

  // Stats thread: the intake's wire::LearnerStats fields; declares workers silent for `timeout_s` lost.
  void fill(wire::LearnerStats& st, double now_s, double timeout_s) {
    std::lock_guard<std::mutex> lock(mu_);
    st.queue_depth(static_cast<std::uint32_t>(queue_.size()));
    st.batches_received(batches_);
    st.batches_lost(batches_lost_);
    st.transitions_received(transitions_);
    if (now_s > prev_fill_s_) {
      st.received_per_s(static_cast<double>(transitions_ - prev_transitions_) / (now_s - prev_fill_s_));
    }
    prev_fill_s_ = now_s;
    prev_transitions_ = transitions_;
    st.policy_lag(lag_hist_.to_wire());
    st.dropped_malformed(drops_.malformed);
    st.dropped_nonfinite(drops_.nonfinite);
    st.dropped_wrong_net(drops_.wrong_net);
    st.dropped_unknown_version(drops_.unknown_version);
    st.dropped_stale(drops_.stale);
    st.dropped_overflow(drops_.overflow);
    const auto now = Clock::now();
    for (auto& [id, w] : workers_) {
      const double silent = std::chrono::duration<double>(now - w.last).count();
      if (!w.lost && silent > timeout_s) {
        w.lost = true;
        lost_sessions_.insert(w.session);
        lost_order_.push_back(w.session);
        if (lost_order_.size() > kPublishedLostSessions) lost_order_.pop_front();
        spdlog::warn("worker {} lost: no heartbeat for {:.1f} s (last policy v{}); session {:016x} is closed, its "
                     "samples are refused from now on", id, silent, w.version, w.session);
      }
      (w.lost ? st.lost_workers() : st.live_workers()).push_back(id);
    }
    st.lost_sessions().assign(lost_order_.begin(), lost_order_.end());
    st.lost_sessions_total(lost_sessions_.size());
    st.dropped_lost_session(drops_.lost_session);
    st.accepted_after_lost(accepted_after_lost_);
  }


 private:
  struct Seen {
    Clock::time_point last;
    std::int64_t version = -1;
    std::uint64_t session = 0;  // of the newest heartbeat accepted
    bool lost = false;
    bool lost_session_heard = false;  // a heartbeat of a lost session arrived (logged once)
  };
  static constexpr std::size_t kPublishedLostSessions = 64;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<rl::Transition> queue_;
  const std::size_t queue_cap_;
  const int max_lag_;
  std::int64_t published_version_;
  transport::DecodeLimits limits_;
  std::uint64_t batches_ = 0, transitions_ = 0, batches_lost_ = 0;
  std::map<std::uint64_t, std::uint64_t> next_seq_;  // worker session -> next expected batch seq
  Drops drops_;
  rl::EpisodeStats outcomes_;
  metrics::Histogram lag_hist_{metrics::kLearnerPolicyLag};  // accepted transitions
  std::map<std::uint32_t, Seen> workers_;
  std::set<std::uint64_t> lost_sessions_;  // every worker session declared lost (never reopened)
  std::deque<std::uint64_t> lost_order_;   // the newest of them, published in the stats
  std::uint64_t accepted_after_lost_ = 0;
  std::int64_t last_log_ns_ = 0;
  double prev_fill_s_ = 0;
  std::uint64_t prev_transitions_ = 0;
};

// Step 2, memory: the replay memory the update loop fills from the intake and consumes. Only the update loop
// touches the memory; its fill level is published for the stats thread through an atomic.
class Memory {
 public:
  explicit Memory(std::size_t size) : memory_(size) {}
  void fill_from(Intake& intake, std::int64_t update) {
    intake.drain_into(memory_, update, std::chrono::milliseconds(100));
    fill_.store(memory_.size(), std::memory_order_relaxed);
  }
  bool full() const { return memory_.full(); }
  const rl::ReplayMemory& data() const { return memory_; }
  // Mean and max policy lag of the memory's transitions relative to `update`.
  std::pair<double, std::int64_t> lag(std::int64_t update) const {
    double sum = 0;
    std::int64_t mx = 0;
    for (const rl::Transition& t : memory_.data()) {
      sum += static_cast<double>(update - t.policy_version);
      mx = std::max(mx, update - t.policy_version);
    }
    return {sum / static_cast<double>(std::max<std::size_t>(1, memory_.size())), mx};
  }
  // Empties the memory after an update; returns how many transitions it consumed.
  std::int64_t consume() {
    const auto n = static_cast<std::int64_t>(memory_.size());
    memory_.clear();
    fill_.store(0, std::memory_order_relaxed);
    return n;
  }
  std::size_t fill() const { return fill_.load(std::memory_order_relaxed); }  // any thread
  std::size_t size() const { return memory_.capacity(); }

 private:
  rl::ReplayMemory memory_;
  std::atomic<std::size_t> fill_{0};
};

// Step 4, stats: what the update loop reports (state, last update, lag, consumption rate), read by the stats
// thread; one mutex.
class StatsBoard {
 public:
  explicit StatsBoard(std::int64_t update) : update_(update) {}
  void set_state(std::string s) {
    std::lock_guard<std::mutex> lock(mu_);
    state_ = std::move(s);
  }
  // Learning progress: the run's episode count, the last update's outcome rates, the last fixed evaluation.
  void record_progress(std::int64_t episodes_total, const rl::EpisodeStats& last, double eval_goal_rate) {
    std::lock_guard<std::mutex> lock(mu_);
    episodes_total_ = episodes_total;
    if (last.agent_episodes > 0) {
      goal_rate_ = last.goal_rate();
      collision_rate_ = last.collision_rate();
      timeout_rate_ = last.timeout_rate();
    }
    if (!std::isnan(eval_goal_rate)) eval_goal_rate_ = eval_goal_rate;
  }
  void record_update(std::int64_t update, double update_s, double lag_mean, std::int64_t lag_max,
                     std::int64_t consumed, double now_s) {
    std::lock_guard<std::mutex> lock(mu_);
    update_ = update;
    last_update_s_ = update_s;
    update_hist_.observe(update_s);
    lag_mean_ = lag_mean;
    lag_max_ = lag_max;
    session_samples_ += consumed;
    consumed_.emplace_back(now_s, session_samples_);
    while (consumed_.size() > 2 && consumed_.back().first - consumed_.front().first > 10.0) consumed_.pop_front();
  }
  double samples_per_s() const {
    std::lock_guard<std::mutex> lock(mu_);
    return rate_locked().first;
  }
  std::int64_t session_samples() const {
    std::lock_guard<std::mutex> lock(mu_);
    return session_samples_;
  }
  void fill(wire::LearnerStats& st) const {
    std::lock_guard<std::mutex> lock(mu_);
    st.state(state_);
    st.update(update_);
    st.policy_version(update_);
    st.update_s(last_update_s_);
    st.update_duration_s(update_hist_.to_wire());
    st.lag_mean(lag_mean_);
    st.lag_max(static_cast<std::int32_t>(lag_max_));
    st.samples_total(static_cast<std::uint64_t>(session_samples_));
    const auto [sps, ups] = rate_locked();
    st.samples_per_s(sps);
    st.updates_per_s(ups);
    st.episodes_total(static_cast<std::uint64_t>(episodes_total_));
    st.goal_rate(goal_rate_);
    st.collision_rate(collision_rate_);
    st.timeout_rate(timeout_rate_);
    st.eval_goal_rate(eval_goal_rate_);
  }

 private:
  // (samples/s, updates/s) over the last ~10 s of updates.
  std::pair<double, double> rate_locked() const {
    if (consumed_.size() < 2) return {0.0, 0.0};
    const double dt = consumed_.back().first - consumed_.front().first;
    if (dt <= 0) return {0.0, 0.0};
    return {static_cast<double>(consumed_.back().second - consumed_.front().second) / dt,
            static_cast<double>(consumed_.size() - 1) / dt};
  }
  mutable std::mutex mu_;
  std::string state_ = "waiting for data";
  std::int64_t update_ = 0;
  double last_update_s_ = 0, lag_mean_ = 0;
  metrics::Histogram update_hist_{metrics::kLearnerUpdateDuration};  // every update of this session
  std::int64_t lag_max_ = 0;
  std::int64_t session_samples_ = 0;
  std::int64_t episodes_total_ = 0;
  double goal_rate_ = kNaN, collision_rate_ = kNaN, timeout_rate_ = kNaN, eval_goal_rate_ = kNaN;
  std::deque<std::pair<double, std::int64_t>> consumed_;  // (time, session samples) for the rates
};

// A thread that calls `fn` about every `period` until destroyed (joined in the destructor, also during unwinding).
class PeriodicThread {
 public:
  PeriodicThread(std::chrono::milliseconds period, std::function<void()> fn)
      : thread_([period, fn = std::move(fn)](std::stop_token stop) {
          std::mutex m;
          std::condition_variable_any cv;
          while (!stop.stop_requested()) {
            fn();
            std::unique_lock<std::mutex> lock(m);
            cv.wait_for(lock, stop, period, [] { return false; });
          }
        }) {}
  ~PeriodicThread() { stop(); }
  void stop() {
    thread_.request_stop();
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::jthread thread_;
};

// The learner service: the steps above around one LearnerSession, its DDS entities, the update loop (step 3)
// and checkpointing (step 5). Members are declared in dependency order, so destruction stops the stats thread
// first, then the DDS readers (whose callbacks use the intake), then the rest.
class LearnerService {
 public:
  LearnerService(const config::TrainConfig& cfg, const LearnerOptions& opt);
  ~LearnerService() { teardown_.arm(); }  // bounds the members' (DDS entities') destruction
  LearnerService(const LearnerService&) = delete;
  LearnerService& operator=(const LearnerService&) = delete;
  LearnerSummary run();

 private:
  bool stop_requested() const {
    return (opt_.stop != nullptr && opt_.stop->load()) || (opt_.minutes > 0 && seconds_since(t0_) > 60.0 * opt_.minutes);
  }
  void publish_weights();
  std::uint32_t quota() const;
  std::uint32_t prefetch() const;
  void publish_stats();
  struct Done {
    double update_s = 0, lag_mean = 0;
    std::string progress;  // outcomes and evaluation for the progress line
  };
  Done train_one(double wait_s);
  struct Learning {
    rl::EpisodeStats episodes;  // ended during this update's collection
    double eval_goal_rate = kNaN, eval_reward = kNaN;  // the fixed evaluation, when due
  };
  Learning learning_progress();
  void log_update(const rl::UpdateStats& us, double update_s, double wait_s, double publish_s, double lag_mean,
                  std::int64_t lag_max, const Intake::Snapshot& in, const Learning& p);
  void save_checkpoint();
  void watch_for_other_learners(wire::LearnerStats& st);

  TeardownDeadline teardown_{"learner"};  // first member: destroyed last
  LearnerOptions opt_;
  RunFolderLock run_lock_;  // before s_: held before the checkpoint is read
  rl::LearnerSession s_;
  const fs::path ckpt_path_;
  rl::Checkpointer checkpointer_;
  const std::uint64_t net_, cfg_hash_, session_;
  const std::size_t mem_size_;
  const std::int64_t target_;
  const Clock::time_point t0_ = Clock::now();
  Intake intake_;
  Memory memory_;
  StatsBoard board_;
  std::mutex other_mu_;
  std::set<std::uint64_t> other_learners_;
  transport::Participant participant_;
  rl::CheckpointCatalogue catalogue_;                  // RUN_DIR/checkpoints/
  transport::CheckpointResponder checkpoint_responder_;  // serves casrl ckpt pull
  transport::WeightPublisher weights_;
  transport::Writer<wire::LearnerStats> stats_writer_;
  transport::Reader<wire::TrajectoryBatch> traj_reader_;
  transport::Reader<wire::WorkerStatus> status_reader_;
  transport::Reader<wire::LearnerStats> peer_reader_;
  config::CsvLog log_;
  std::mutex last_stats_mu_;
  wire::LearnerStats last_stats_;  // what --metrics serves (the newest stats sample)
  std::unique_ptr<metrics::MetricsServer> metrics_;
  std::unique_ptr<PeriodicThread> stats_thread_;  // last: stopped and joined first
};

rl::LearnerSession open_session(const config::TrainConfig& cfg_in, const LearnerOptions& opt, const fs::path& ckpt) {
  config::TrainConfig cfg = cfg_in;
  if (opt.updates >= 0) cfg.set_updates(opt.updates);
  if (!fs::exists(ckpt)) return rl::LearnerSession::fresh(cfg);
  // A restart: the checkpoint's method wins; run-length settings come from this invocation.
  rl::LearnerSession s = rl::LearnerSession::resume(config::read_checkpoint(ckpt), cfg, ckpt.string());
  spdlog::info("resumed from {} at update {}", ckpt.string(), s.update);
  return s;
}

LearnerService::LearnerService(const config::TrainConfig& cfg, const LearnerOptions& opt)
    : opt_(opt),
      run_lock_(opt.run_dir),
      s_(open_session(cfg, opt, opt.run_dir / rl::kCheckpointName)),
      ckpt_path_(opt.run_dir / rl::kCheckpointName),
      checkpointer_(ckpt_path_, s_.cfg.checkpoint_every()),
      net_(rl::net_hash(s_.cfg)),
      cfg_hash_(config::config_hash(s_.cfg)),
      session_(random_session()),
      mem_size_(static_cast<std::size_t>(s_.cfg.ppo().memory_size())),
      target_(s_.cfg.updates() > 0 ? s_.cfg.updates() : kOpenEnded),
      intake_(opt.queue_transitions > 0 ? opt.queue_transitions : 4 * mem_size_, opt.max_policy_lag, net_, s_.update),
      memory_(mem_size_),
      board_(s_.update),
      participant_({opt.domain}, "casrl-learner"),
      catalogue_(opt.run_dir, opt.catalogue),
      checkpoint_responder_(participant_, opt.run_dir),
      weights_(participant_, session_, net_, cfg_hash_),
      stats_writer_(participant_, transport::Topic::kLearnerStats),
      traj_reader_(participant_, transport::Topic::kTrajectories, [this](wire::TrajectoryBatch& b) { intake_.batch(b); }),
      status_reader_(participant_, transport::Topic::kWorkerStatus,
                     [this](wire::WorkerStatus& st) { intake_.heartbeat(st); }),
      peer_reader_(participant_, transport::Topic::kLearnerStats,
                   [this](wire::LearnerStats& st) { watch_for_other_learners(st); }),
      log_(opt.run_dir / "learner_log.csv", config::learner_log_columns(), /*append=*/true, /*resumed_at=*/s_.update) {
  // The metrics port first: a port in use stops the start before this learner publishes anything.
  metrics_ = metrics::serve_metrics(opt.metrics, [this](metrics::Exposition& e) {
    transport::FleetSnapshot snap;
    {
      std::lock_guard<std::mutex> lock(last_stats_mu_);
      if (last_stats_.learner_session() != 0) snap.learner = last_stats_;
    }
    transport::describe_fleet(snap, e);
  });
  rl::prepare_run_folder(opt.run_dir, s_.cfg);
  checkpointer_.remove_partial_writes();
  spdlog::info("learner session {:016x}: config hash {}, net hash {:016x}, DDS domain {}", session_,
               config::hash_string(cfg_hash_), net_, opt.domain);
  // Publish (or, after a restart, republish) the weights before taking any data.
  publish_weights();
  // Stats published about once a second by their own thread (an update may take longer than that).
  stats_thread_ = std::make_unique<PeriodicThread>(std::chrono::milliseconds(1000), [this] { publish_stats(); });
}

// Two learners on one domain would make every worker flip between their weights: say so, loudly.
void LearnerService::watch_for_other_learners(wire::LearnerStats& st) {
  if (st.learner_session() == session_) return;
  std::lock_guard<std::mutex> lock(other_mu_);
  if (other_learners_.insert(st.learner_session()).second) {
    spdlog::error("another learner (session {:016x}, update {}) runs on DDS domain {}: workers will mix both "
                  "policies; give each fleet its own --domain",
                  st.learner_session(), st.update(), opt_.domain);
  }
}

// Each worker's share of the next memory, less what is already queued (so a backlog, e.g. from workers that joined
// on the first version's full quota, drains instead of ageing). At least 1 worker is assumed, so a first joiner
// fills the memory alone.
std::uint32_t LearnerService::quota() const {
  if (!opt_.flow_control) return transport::kUnlimitedQuota;
  const std::size_t queued = intake_.queued();
  // 1/32 slack covers transitions dropped as stale on arrival (the learner waits for the last batch of a quota,
  // so slack costs collection time); any surplus is subtracted from the next quota.
  const std::size_t need = mem_size_ > queued ? mem_size_ - queued : 0;
  const std::size_t want = need + need / 32;
  const auto k = static_cast<std::size_t>(std::max(1, traj_reader_.matched()));
  return static_cast<std::uint32_t>((want + k - 1) / k);
}

// How far workers may run ahead of their credit: `prefetch` shares of the memory, in transitions.
std::uint32_t LearnerService::prefetch() const {
  const auto k = static_cast<std::size_t>(std::max(1, traj_reader_.matched()));
  return static_cast<std::uint32_t>(static_cast<std::size_t>(std::max(0, opt_.prefetch)) * ((mem_size_ + k - 1) / k));
}

void LearnerService::publish_weights() {
  // The intake accepts the version before any worker can have it: a worker on a fast link can act on new weights
  // and send its first batch before write() returns here, and that batch was counted as an unknown version.
  intake_.set_published(s_.update);
  if (!weights_.publish(s_.update, s_.core->actor().params(), s_.core->critic().params(), quota(), prefetch())) {
    spdlog::warn("weights v{} were not accepted by DDS", s_.update);
  }
}

void LearnerService::publish_stats() {
  wire::LearnerStats st;
  st.learner_session(session_);
  board_.fill(st);
  st.memory_fill(static_cast<std::uint32_t>(memory_.fill()));
  st.target_updates(target_ == kOpenEnded ? 0 : target_);
  st.wall_s(seconds_since(t0_));
  st.memory_size(static_cast<std::uint32_t>(mem_size_));
  st.max_policy_lag(opt_.max_policy_lag);
  st.matched_workers(static_cast<std::uint32_t>(traj_reader_.matched()));
  st.restarts(opt_.restarts);
  intake_.fill(st, seconds_since(t0_), opt_.worker_timeout_s);
  st.send_time_ns(transport::monotonic_ns());
  stats_writer_.write(st);
  std::lock_guard<std::mutex> lock(last_stats_mu_);
  last_stats_ = st;
}

void LearnerService::save_checkpoint() { checkpointer_.write(s_.checkpoint(seconds_since(t0_))); }

// Step 3, one update: PPO over the full memory, publish the new weights, log, checkpoint on cadence.
LearnerService::Done LearnerService::train_one(double wait_s) {
  const std::int64_t u = s_.update + 1;
  const auto [lag_mean, lag_max] = memory_.lag(s_.update);
  board_.set_state("training");
  const auto tu = Clock::now();
  const rl::UpdateStats us = s_.core->update(memory_.data(), u);
  const double update_s = seconds_since(tu);
  const auto tp = Clock::now();
  const std::int64_t consumed = memory_.consume();
  s_.update = u;
  s_.stats.set_samples(s_.stats.samples() + consumed);
  board_.record_update(u, update_s, lag_mean, lag_max, consumed, seconds_since(t0_));
  publish_weights();
  const double publish_s = seconds_since(tp);
  const Learning p = learning_progress();
  log_update(us, update_s, wait_s, publish_s, lag_mean, lag_max, intake_.snapshot(), p);
  if (checkpointer_.due(s_.update)) {
    save_checkpoint();
    catalogue_.add(s_.update, ckpt_path_, s_.core->actor(), s_.cfg);
  }
  std::string prog;
  if (p.episodes.agent_episodes > 0) {
    prog = fmt::format(" | goal {:.2f} coll {:.2f} timeout {:.2f}", p.episodes.goal_rate(), p.episodes.collision_rate(),
                       p.episodes.timeout_rate());
  }
  if (!std::isnan(p.eval_goal_rate)) prog += fmt::format(" | eval goal {:.2f}", p.eval_goal_rate);
  return {update_s, lag_mean, prog};
}

// The workers' episode outcomes since the previous update (into the checkpoint's stats) and, every eval_every
// updates, the same fixed evaluation as `casrl train` (after the weights went out, so workers act meanwhile).
LearnerService::Learning LearnerService::learning_progress() {
  Learning p;
  p.episodes = intake_.take_outcomes();
  s_.stats.set_episodes(s_.stats.episodes() + p.episodes.agent_episodes);
  s_.stats.set_goals(s_.stats.goals() + p.episodes.goals);
  s_.stats.set_collisions(s_.stats.collisions() + p.episodes.collisions);
  s_.stats.set_timeouts(s_.stats.timeouts() + p.episodes.timeouts);
  const int eval_eps = s_.cfg.eval_episodes();
  if (eval_eps > 0 && s_.cfg.eval_every() > 0 && s_.update % s_.cfg.eval_every() == 0) {
    const rl::EvalResult e = rl::evaluate_fixed(s_.core->actor(), s_.cfg, eval_eps, s_.update);
    p.eval_goal_rate = e.goal_rate;
    p.eval_reward = e.mean_reward;
    spdlog::info("update {}: fixed evaluation ({} episodes) goal rate {:.3f}, mean reward {:.3f}", s_.update, eval_eps,
                 e.goal_rate, e.mean_reward);
  }
  board_.record_progress(s_.stats.episodes(), p.episodes, p.eval_goal_rate);
  return p;
}

void LearnerService::log_update(const rl::UpdateStats& us, double update_s, double wait_s, double publish_s,
                                double lag_mean, std::int64_t lag_max, const Intake::Snapshot& in, const Learning& p) {
  const double sps = board_.samples_per_s();
  const Drops& d = in.drops;
  const rl::EpisodeStats& es = p.episodes;
  try {
    config::CsvRow row = log_.new_row();
    row.set("update", fmt::format("{}", s_.update))
        .set("wall_s", fmt::format("{:.3f}", seconds_since(t0_)))
        .set("samples", fmt::format("{}", s_.stats.samples()))
        .set("samples_per_s", fmt::format("{:.1f}", sps))
        .set("update_s", fmt::format("{:.4f}", update_s))
        .set("wait_s", fmt::format("{:.4f}", wait_s))
        .set("publish_s", fmt::format("{:.4f}", publish_s))
        .set("lag_mean", fmt::format("{:.3f}", lag_mean))
        .set("lag_max", fmt::format("{}", lag_max))
        .set("queue_depth", fmt::format("{}", in.queued))
        .set("dropped_malformed", fmt::format("{}", d.malformed))
        .set("dropped_nonfinite", fmt::format("{}", d.nonfinite))
        .set("dropped_wrong_net", fmt::format("{}", d.wrong_net))
        .set("dropped_unknown_version", fmt::format("{}", d.unknown_version))
        .set("dropped_stale", fmt::format("{}", d.stale))
        .set("dropped_overflow", fmt::format("{}", d.overflow))
        .set("live_workers", fmt::format("{}", in.live));
    rl::set_loss_columns(row, us);
    rl::set_episode_columns(row, es);
    rl::set_eval_columns(row, p.eval_goal_rate, p.eval_reward);
    log_.row(row);
  } catch (const OutputError& e) {
    // The log cannot be written (full disk?): keep the training reached, then report the error (exit 4).
    spdlog::error("{}; writing the checkpoint and stopping", e.what());
    save_checkpoint();
    spdlog::info("checkpoint {} (update {})", ckpt_path_.string(), s_.update);
    throw;
  }
}

LearnerSummary LearnerService::run() {
  Progress progress("learner", target_ == kOpenEnded ? 0 : target_ - s_.update, "updates");
  const std::int64_t first_update = s_.update;
  auto wait_start = Clock::now();
  while (s_.update < target_ && !stop_requested()) {
    memory_.fill_from(intake_, s_.update);
    if (!memory_.full()) continue;
    const Done done = train_one(seconds_since(wait_start));
    wait_start = Clock::now();
    if (opt_.progress) {
      const Intake::Snapshot in = intake_.snapshot();
      progress.tick(1, fmt::format("update {} | {:.0f} samples/s | update {:.2f} s | lag {:.2f} | workers {} | "
                                   "dropped {}{}",
                                   s_.update, board_.samples_per_s(), done.update_s, done.lag_mean, in.live,
                                   in.drops.total(), done.progress));
    }
  }
  board_.set_state("stopping");
  save_checkpoint();
  spdlog::info("checkpoint {} (update {})", ckpt_path_.string(), s_.update);
  // The last checkpoint is the one a user pulls or pins after training: always catalogued (when this session
  // trained; the every-M cadence may have skipped it).
  if (s_.update > first_update) catalogue_.add_final(s_.update, ckpt_path_, s_.core->actor(), s_.cfg);
  stats_thread_->stop();
  publish_stats();
  if (opt_.progress) progress.finish(fmt::format("update {}", s_.update));
  LearnerSummary out;
  out.update = s_.update;
  out.samples = board_.session_samples();
  out.wall_s = seconds_since(t0_);
  return out;
}

}  // namespace

LearnerSummary run_learner(const config::TrainConfig& cfg, const LearnerOptions& opt) {
  // The run folder first: nothing is built (no DDS participant) when it cannot be written.
  ensure_writable_dir(opt.run_dir);
  LearnerService service(cfg, opt);
  return service.run();
}

}  // namespace casrl::learner
