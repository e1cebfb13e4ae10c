#include "policy_service.h"

#include "act_request.h"

#include <casrl.h>
#include <casrl_ros.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "casrl/policy.h"
#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"
#include "metrics/histograms.h"
#include "metrics/metrics_server.h"
#include "policy/policy_internal.h"
#include "rl/checkpoint_catalogue.h"
#include "rl/learner_core.h"
#include "snn/net.h"
#include "transport/channels.h"
#include "transport/fleet_metrics.h"
#include "transport/monitor.h"
#include "transport/codec.h"
#include "transport/dds.h"
#include "transport/rpc.h"

namespace casrl::policy_server {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using ActRequest = casrl_msgs::srv::dds_::Act_Request_;
using ActReply = casrl_msgs::srv::dds_::Act_Response_;

namespace {

constexpr std::size_t kMaxQueued = 1 << 16;  // beyond this requests are refused (kInternal, "overloaded")

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// Identity of a file for replacement detection: an atomic replace (rename) changes the inode.
struct FileStamp {
  ino_t inode = 0;
  std::int64_t mtime_ns = 0;
  off_t size = -1;
  bool operator==(const FileStamp&) const = default;
};

std::optional<FileStamp> stamp(const fs::path& p) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) return std::nullopt;
  return FileStamp{st.st_ino, static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec,
                   st.st_size};
}

std::string hostname() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "?";
  return buf;
}

// A request as the batcher sees it: the decoded request plus where its reply goes.
struct Pending : DecodedRequest {
  transport::RequestId id;
  Clock::time_point arrived;
};

double percentile(std::vector<double>& v, double q) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

struct PolicyServer::Impl {
  ServerOptions opt;
  std::string source_label;
  std::uint64_t session = 0;
  policy::Options popt;

  // The policy: `staged` is set by the sources, taken by the batch thread between batches (only it uses `current`).
  mutable std::mutex slot_mu;
  std::unique_ptr<policy::Policy> staged;
  std::string model_id;                // of the newest policy staged or current
  std::unique_ptr<policy::Policy> current;

  std::mutex q_mu;
  std::condition_variable q_cv;
  std::deque<Pending> queue;

  mutable std::mutex st_mu;
  ServerCounters counters;
  std::vector<double> window_latency_s;  // since the last stats sample
  metrics::Histogram latency_hist{metrics::kServerRequestDuration};  // every request answered
  metrics::Histogram batch_hist{metrics::kServerBatchRequests};      // every forward pass
  wire::PolicyServerStats last_stats;    // the newest sample published (for --metrics)
  std::uint64_t window_requests = 0, window_batches = 0, window_batched = 0;
  Clock::time_point window_start = Clock::now();

  std::atomic<bool> done{false};
  std::unique_ptr<transport::Participant> participant;
  std::unique_ptr<transport::ServiceServer<ActRequest, ActReply>> service;
  std::unique_ptr<transport::Writer<wire::PolicyServerStats>> stats_writer;
  std::unique_ptr<transport::DdsWeightSource> follow;
  std::thread batch_thread, source_thread, stats_thread;

  // ---- the policy sources ---------------------------------------------------------------------------------------
  void stage(policy::Policy p, const std::string& why) {
    spdlog::info("policy v{} ({}) staged: {}", p.version(), p.model_id(), why);
    std::lock_guard<std::mutex> lock(slot_mu);
    model_id = p.model_id();
    staged = std::make_unique<policy::Policy>(std::move(p));
  }

  void watch_checkpoint() {
    std::optional<FileStamp> seen = stamp(opt.checkpoint);
    while (!done.load()) {
      for (double t = 0; t < opt.reload_poll_s && !done.load(); t += 0.02) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      const std::optional<FileStamp> now = stamp(opt.checkpoint);
      if (!now || now == seen) continue;
      seen = now;
      try {
        // Read once, then decode those bytes: a file replaced again meanwhile cannot give a mixed policy.
        const std::string bytes = read_file(opt.checkpoint);
        stage(policy::Policy::from_checkpoint_bytes(bytes, opt.checkpoint.string(), popt),
              "checkpoint " + opt.checkpoint.string() + " replaced");
      } catch (const std::exception& e) {
        spdlog::warn("checkpoint {} changed but does not load ({}); still serving the previous policy",
                     opt.checkpoint.string(), e.what());
      }
    }
  }

  void follow_weights() {
    const config::TrainConfig& cfg = *opt.follow;
    std::int64_t have = -1;
    std::uint64_t have_session = 0;
    rl::Weights w;
    w.actor = snn::make_actor<float>(cfg.actor().encoder(), config::actor_config(cfg))->params();
    w.critic = snn::make_critic<float>(cfg.critic().kind(), config::critic_config(cfg))->params();
    while (!done.load()) {
      if (!follow->wait_newer(have, 0.2)) continue;
      if (!follow->fetch(have, w)) continue;
      const bool new_session = follow->latest_session() != have_session;
      have = w.version;
      have_session = follow->latest_session();
      try {
        auto actor = snn::make_actor<float>(cfg.actor().encoder(), config::actor_config(cfg));
        actor->params().copy_values_from(w.actor);
        actor->params_changed();
        stage(policy::make_policy(std::move(actor), cfg, w.version, popt),
              new_session ? "weights from a learner session" : "new weights from the learner");
      } catch (const std::exception& e) {
        spdlog::warn("weights v{} from the learner do not load: {}", w.version, e.what());
      }
    }
  }

  // ---- requests ---------------------------------------------------------------------------------------------------
  void on_request(ActRequest& rq, const transport::RequestId& id) {
    Pending p;
    p.id = id;
    p.arrived = Clock::now();
    static_cast<DecodedRequest&>(p) = decode_request(rq);
    {
      std::lock_guard<std::mutex> lock(q_mu);
      if (queue.size() >= kMaxQueued) {
        p.pre = policy::Status::kInternal;
        p.pre_message = "server overloaded (request queue full)";
      }
      queue.push_back(std::move(p));
    }
    q_cv.notify_one();
  }

  void swap_if_staged() {
    std::unique_ptr<policy::Policy> next;
    {
      std::lock_guard<std::mutex> lock(slot_mu);
      next = std::move(staged);
    }
    if (!next) return;
    const std::int64_t from = current ? current->version() : -1;
    current = std::move(next);
    std::lock_guard<std::mutex> lock(st_mu);
    counters.version = current->version();
    ++counters.swaps;
    spdlog::info("serving policy v{} (was v{})", current->version(), from);
  }

  void answer(std::vector<Pending>& batch) {
    std::vector<policy::Decision> out(batch.size());
    std::vector<policy::RobotState> states;
    std::vector<std::size_t> where;
    states.reserve(batch.size());
    for (std::size_t i = 0; i < batch.size(); ++i) {
      Pending& p = batch[i];
      if (p.pre != policy::Status::kOk) {
        out[i].status = p.pre;
        out[i].message = p.pre_message;
      } else if (!current) {
        out[i].status = policy::Status::kNoPolicy;
        out[i].message = "no policy loaded yet (waiting for the learner's weights?)";
      } else if (!p.model_id.empty() && p.model_id != current->model_id()) {
        out[i].status = policy::Status::kUnknownModel;
        out[i].message = fmt::format("unknown model id '{}' (this server serves '{}')", p.model_id,
                                     current->model_id());
      } else {
        states.push_back(std::move(p.state));
        where.push_back(i);
      }
    }
    std::vector<policy::Decision> got(states.size());
    if (!states.empty()) {
      try {
        current->act(states, got);
      } catch (const std::exception& e) {
        for (auto& d : got) d = policy::Decision{policy::Status::kInternal, e.what()};
      }
      for (std::size_t k = 0; k < where.size(); ++k) out[where[k]] = std::move(got[k]);
    }
    const auto batch_size = static_cast<std::uint32_t>(states.size());
    std::vector<double> lat;
    lat.reserve(batch.size());
    std::uint64_t replied = 0;
    for (std::size_t i = 0; i < batch.size(); ++i) {
      const policy::Decision& d = out[i];
      ActReply rep;
      rep.error_code(static_cast<std::int32_t>(d.status));
      rep.error_message(d.message);
      rep.robot_id(batch[i].robot_id);
      rep.action(d.action);
      rep.speed_mps(d.speed_mps);
      rep.dheading_rad(d.dheading_rad);
      rep.policy_version(d.policy_version);
      rep.neighbours_used(static_cast<std::uint32_t>(d.neighbours_used));
      rep.batch_size(batch_size);
      const double latency = seconds(Clock::now() - batch[i].arrived);
      rep.server_latency_s(latency);
      if (service->reply(batch[i].id, rep)) ++replied;
      lat.push_back(latency);
    }
    std::lock_guard<std::mutex> lock(st_mu);
    counters.requests += batch.size();
    counters.replies += replied;
    ++counters.batches;
    for (const auto& d : out) ++counters.by_status[static_cast<int>(d.status)];
    window_requests += batch.size();
    if (batch_size > 0) {
      ++window_batches;
      window_batched += batch_size;
      batch_hist.observe(batch_size);
    }
    for (double l : lat) latency_hist.observe(l);
    if (window_latency_s.size() < 200000) window_latency_s.insert(window_latency_s.end(), lat.begin(), lat.end());
  }

  void batch_loop() {
    const auto window = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(opt.batch_window_s));
    const auto quiet = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(opt.batch_quiet_s));
    const auto max_batch = static_cast<std::size_t>(std::max(1, opt.max_batch));
    std::vector<Pending> batch;
    while (true) {
      batch.clear();
      {
        std::unique_lock<std::mutex> lock(q_mu);
        q_cv.wait_for(lock, std::chrono::milliseconds(20), [&] { return done.load() || !queue.empty(); });
        if (queue.empty()) {
          if (done.load()) break;
          lock.unlock();
          service->poll();
          swap_if_staged();
          continue;
        }
        // The first request waits at most `window` for others to join its batch, and no longer than `quiet`
        // after the newest one: robots stepping in lockstep arrive in one burst, and once it is over, waiting
        // for the rest of the window only adds latency.
        const auto deadline = queue.front().arrived + window;
        while (!done.load() && queue.size() < max_batch) {
          const auto now = Clock::now(), until = std::min(deadline, queue.back().arrived + quiet);
          if (now >= until) break;
          q_cv.wait_until(lock, until);
        }
        const std::size_t n = std::min(max_batch, queue.size());
        for (std::size_t i = 0; i < n; ++i) {
          batch.push_back(std::move(queue.front()));
          queue.pop_front();
        }
      }
      swap_if_staged();  // versions change between batches only
      answer(batch);
      service->poll();
    }
  }

  // ---- stats ------------------------------------------------------------------------------------------------------
  void publish_stats() {
    wire::PolicyServerStats st;
    st.server_session(session);
    st.source(source_label);
    {
      std::lock_guard<std::mutex> lock(slot_mu);
      st.model_id(model_id);
    }
    {
      std::lock_guard<std::mutex> lock(st_mu);
      const auto now = Clock::now();
      const double dt = std::max(1e-9, seconds(now - window_start));
      st.policy_version(counters.version);
      st.version_swaps(counters.swaps);
      st.requests_per_s(static_cast<double>(window_requests) / dt);
      st.mean_batch_size(window_batches > 0 ? static_cast<double>(window_batched) / static_cast<double>(window_batches)
                                            : 0.0);
      st.latency_p50_s(percentile(window_latency_s, 0.50));
      st.latency_p99_s(percentile(window_latency_s, 0.99));
      st.request_duration_s(latency_hist.to_wire());
      st.batch_requests(batch_hist.to_wire());
      st.requests_total(counters.requests);
      st.replies_total(counters.replies);
      for (int k = 0; k < policy::kNumStatus; ++k) {
        st.error_kinds().push_back(policy::status_name(static_cast<policy::Status>(k)));
        st.errors_by_kind().push_back(counters.by_status[k]);
      }
      window_latency_s.clear();
      window_requests = window_batches = window_batched = 0;
      window_start = now;
    }
    st.matched_clients(static_cast<std::uint32_t>(service->matched_clients()));
    st.pid(static_cast<std::int32_t>(::getpid()));
    st.host(hostname());
    st.send_time_ns(transport::monotonic_ns());
    stats_writer->write(st);
    std::lock_guard<std::mutex> lock(st_mu);
    last_stats = st;
  }

  void stats_loop() {
    int ticks = 0;
    while (!done.load()) {
      for (double t = 0; t < opt.stats_period_s && !done.load(); t += 0.05) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      publish_stats();
      if (++ticks % 10 == 0) {
        const ServerCounters c = [&] {
          std::lock_guard<std::mutex> lock(st_mu);
          return counters;
        }();
        std::uint64_t refused = 0;
        for (int k = static_cast<int>(policy::Status::kBadSize); k < policy::kNumStatus; ++k) refused += c.by_status[k];
        spdlog::info("policy v{}: {} requests answered in {} batches, {} refused", c.version, c.replies, c.batches,
                     refused);
      }
    }
  }
};

PolicyServer::PolicyServer(const ServerOptions& opt) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.opt = opt;
  m.popt.max_neighbours = opt.max_neighbours;
  std::random_device rd;
  m.session = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  if (opt.batch_window_s < 0 || opt.batch_window_s > 1.0) throw UsageError("--batch-window must be in [0, 1] s");
  if (opt.max_batch < 1) throw UsageError("--max-batch must be >= 1");
  // The first policy before anything is served (a bad file fails the start, naming the problem).
  switch (opt.source) {
    case Source::kCheckpoint:
      m.source_label = "checkpoint " + opt.checkpoint.string();
      m.stage(policy::Policy::from_checkpoint(opt.checkpoint.string(), m.popt), "start");
      break;
    case Source::kPin: {
      std::int64_t v = -1;
      const fs::path f = rl::catalogue_file(opt.run_dir, opt.pin_version, &v);
      m.source_label = fmt::format("pin v{} from {}", v, opt.run_dir.string());
      m.stage(policy::Policy::from_checkpoint(f.string(), m.popt), "pinned " + f.string());
      break;
    }
    case Source::kFollow:
      if (!opt.follow) throw UsageError("--follow needs the learner's configuration (--preset / --config / --set)");
      m.source_label = "follow";
      if (!opt.checkpoint.empty()) {
        m.stage(policy::Policy::from_checkpoint(opt.checkpoint.string(), m.popt), "start (until the learner's weights)");
      }
      break;
  }
  m.swap_if_staged();
  m.participant = std::make_unique<transport::Participant>(transport::DdsOptions{opt.domain}, "casrl-policy-server");
  m.stats_writer =
      std::make_unique<transport::Writer<wire::PolicyServerStats>>(*m.participant, transport::Topic::kPolicyServerStats);
  if (opt.source == Source::kFollow) {
    const config::TrainConfig& cfg = *opt.follow;
    rl::Weights shape;
    shape.actor = snn::make_actor<float>(cfg.actor().encoder(), config::actor_config(cfg))->params();
    shape.critic = snn::make_critic<float>(cfg.critic().kind(), config::critic_config(cfg))->params();
    m.follow = std::make_unique<transport::DdsWeightSource>(*m.participant, shape, rl::net_hash(cfg));
  }
  m.service = std::make_unique<transport::ServiceServer<ActRequest, ActReply>>(
      *m.participant, transport::Service::kAct,
      [&m](ActRequest& rq, const transport::RequestId& id) { m.on_request(rq, id); });
  // Logged before the threads start: this thread's first use of spdlog then happens-before theirs (spdlog's lazily
  // built registry is inside the uninstrumented libspdlog, so TSan could not see the two first uses ordered).
  spdlog::info("policy server on DDS domain {}{} ({}), service {} / {}; batch window {:.0f} us, max batch {}",
               opt.domain, m.participant->secured() ? " (DDS-Security)" : "", m.source_label, transport::request_topic(transport::Service::kAct),
               transport::reply_topic(transport::Service::kAct), 1e6 * opt.batch_window_s, opt.max_batch);
  try {
    m.batch_thread = std::thread([&m] { m.batch_loop(); });
    m.stats_thread = std::thread([&m] { m.stats_loop(); });
    if (opt.source == Source::kCheckpoint) m.source_thread = std::thread([&m] { m.watch_checkpoint(); });
    if (opt.source == Source::kFollow) m.source_thread = std::thread([&m] { m.follow_weights(); });
  } catch (...) {
    // A thread that could not start: stop and join the ones that did before the members go.
    m.done.store(true);
    m.q_cv.notify_all();
    for (std::thread* t : {&m.batch_thread, &m.stats_thread, &m.source_thread}) {
      if (t->joinable()) t->join();
    }
    throw;
  }
}

PolicyServer::~PolicyServer() {
  teardown_.arm();
  Impl& m = *impl_;
  // Answer what is queued, then stop taking requests, then the sources and the stats.
  m.done.store(true);
  m.q_cv.notify_all();
  if (m.batch_thread.joinable()) m.batch_thread.join();  // answers what is queued first
  // The stats thread reads the service (its matched clients), also in its last round after `done`: it ends before
  // the service goes (it was joined after the reset, a use of a destroyed service that TSan found and that crashed
  // the server on exit, SIGSEGV, when the last round came late).
  if (m.stats_thread.joinable()) m.stats_thread.join();
  m.service.reset();
  if (m.source_thread.joinable()) m.source_thread.join();
  m.follow.reset();
  m.stats_writer.reset();
  m.participant.reset();
}

ServerCounters PolicyServer::counters() const {
  std::lock_guard<std::mutex> lock(impl_->st_mu);
  return impl_->counters;
}

std::string PolicyServer::model_id() const {
  std::lock_guard<std::mutex> lock(impl_->slot_mu);
  return impl_->model_id;
}

wire::PolicyServerStats PolicyServer::last_stats() const {
  std::lock_guard<std::mutex> lock(impl_->st_mu);
  return impl_->last_stats;
}

int run_policy_server(const ServerOptions& opt) {
  PolicyServer server(opt);
  const auto metrics = metrics::serve_metrics(opt.metrics, [&server](metrics::Exposition& e) {
    transport::FleetSnapshot snap;
    const wire::PolicyServerStats st = server.last_stats();
    if (st.server_session() != 0) snap.servers[st.server_session()] = {st, 0.0, false};
    transport::describe_fleet(snap, e);
  });
  while (opt.stop == nullptr || !opt.stop->load()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  spdlog::info("policy server stopping");
  return 0;
}

}  // namespace casrl::policy_server
