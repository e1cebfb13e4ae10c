#include "worker_service.h"

#include <casrl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

#include "config/config.h"
#include "core/teardown_deadline.h"
#include "core/error.h"
#include "core/progress.h"
#include "metrics/metrics_server.h"
#include "rl/learner_core.h"
#include "rl/rollout.h"
#include "snn/net.h"
#include "transport/channels.h"
#include "transport/codec.h"
#include "transport/dds.h"
#include "transport/fleet_metrics.h"
#include "transport/monitor.h"

namespace casrl::worker {

using Clock = std::chrono::steady_clock;

namespace {

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// What scenario commands have changed relative to the configuration (unset: follow the configuration).
struct ScenarioOverride {
  std::optional<std::string> family;
  std::optional<std::pair<int, int>> agents;
  std::optional<sim::PolicyMix> mix;
  std::optional<std::uint64_t> seed;
};

sim::ScenarioConfig effective_scenario(const config::TrainConfig& cfg, std::int64_t update, const ScenarioOverride& o) {
  sim::ScenarioConfig sc = config::scenario_config(cfg, config::max_agents_at(cfg, update));
  if (o.family) sc.family = sim::parse_family(*o.family);
  if (o.agents) {
    sc.min_agents = o.agents->first;
    sc.max_agents = o.agents->second;
  }
  if (o.mix) sc.mix = *o.mix;
  return sc;
}

std::string describe(const sim::ScenarioConfig& sc, std::uint64_t seed) {
  return fmt::format("family={} agents={}-{} mix={:.2f}/{:.2f}/{:.2f} seed={}", sim::to_string(sc.family),
                     sc.min_agents, sc.max_agents, sc.mix.noncooperative, sc.mix.learning, sc.mix.static_, seed);
}

std::string hostname() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0) return "?";
  return buf;
}

}  // namespace

namespace {

// Step 1, commands: scenario commands arrive on a DDS thread and wait here for the acting loop (one mutex).
class CommandInbox {
 public:
  explicit CommandInbox(std::uint32_t worker_id) : worker_id_(worker_id) {}
  void receive(const wire::ScenarioCommand& c) {  // DDS thread
    if (c.worker_id() != worker_id_ && c.worker_id() != 0xFFFFFFFFU) return;
    std::lock_guard<std::mutex> lock(mu_);
    commands_.push_back(c);
  }
  std::deque<wire::ScenarioCommand> take() {
    std::deque<wire::ScenarioCommand> todo;
    std::lock_guard<std::mutex> lock(mu_);
    todo.swap(commands_);
    return todo;
  }

 private:
  const std::uint32_t worker_id_;
  std::mutex mu_;
  std::deque<wire::ScenarioCommand> commands_;
};

// Step 1b, liveliness: the learner's stats list the worker sessions it declared lost (heartbeat silent past its
// timeout: a SIGSTOPped worker, a network cut). It refuses their samples from then on, so a worker that finds its
// own session there re-registers with a new one (DDS thread -> acting loop through an atomic).
class LossNotice {
 public:
  explicit LossNotice(std::uint64_t session) : session_(session) {}
  void receive(const wire::LearnerStats& st) {  // DDS thread
    const std::uint64_t mine = session_.load();
    for (std::uint64_t s : st.lost_sessions()) {
      if (s == mine) declared_lost_.store(true);
    }
  }
  // Acting loop: true once, when the current session was declared lost; the caller then switches to `next`.
  bool take(std::uint64_t next) {
    if (!declared_lost_.exchange(false)) return false;
    session_.store(next);
    return true;
  }

 private:
  std::atomic<std::uint64_t> session_;
  std::atomic<bool> declared_lost_{false};
};

// Step 2, flow control (wire::PolicyWeights): each version sets the credit to its quota (the learner already
// subtracts any surplus it holds, so a worker carries no debt: segments end in bursts and overshoot); the worker
// acts while credit > -prefetch (transitions). Rescue: with no new weights for a while (a lost worker's share
// missing, say), another quota is granted so the fleet cannot stall.
class Credit {
 public:
  explicit Credit(const transport::DdsWeightSource& weights) : weights_(weights) {}
  bool unlimited() const { return weights_.quota() == transport::kUnlimitedQuota; }
  void first_version() {
    last_version_ = Clock::now();
    if (!unlimited()) credit_ = weights_.quota();
  }
  void new_version() {
    const double dt = seconds_since(last_version_);
    interval_s_ = 0.8 * interval_s_ + 0.2 * dt;
    last_version_ = Clock::now();
    if (!unlimited()) credit_ = weights_.quota();
  }
  void rescue() {
    if (!unlimited()) credit_ += std::max<std::int64_t>(weights_.quota(), 256);
    last_version_ = Clock::now();
  }
  void spend(std::int64_t n) { credit_ -= n; }
  bool may_act() const { return unlimited() || credit_ > -static_cast<std::int64_t>(weights_.prefetch()); }
  double stall_s() const { return std::max(1.0, 2.0 * interval_s_); }  // no new weights this long: rescue
  double since_version_s() const { return seconds_since(last_version_); }

 private:
  const transport::DdsWeightSource& weights_;
  std::int64_t credit_ = 0;
  Clock::time_point last_version_ = Clock::now();
  double interval_s_ = 1.0;  // running mean of the time between versions
};

// The worker service: DDS entities, the networks it acts with, the steps of its loop (wait for weights, take new
// weights, apply commands, act, heartbeat). Only DDS threads run besides the caller's; their callbacks touch only
// the command inbox and the weight source, both declared before the readers that feed them.
class WorkerService {
 public:
  WorkerService(const config::TrainConfig& cfg, const WorkerOptions& opt);
  ~WorkerService() { teardown_.arm(); }  // bounds the members' (DDS entities') destruction
  WorkerService(const WorkerService&) = delete;
  WorkerService& operator=(const WorkerService&) = delete;
  int run();

 private:
  bool stopping() const { return opt_.stop != nullptr && opt_.stop->load(); }
  bool wait_for_weights();  // false: stop requested or gave up (exit_code_ set)
  void apply_weights();
  void take_new_weights();
  void apply_commands();
  void set_scenario();
  std::int64_t act();  // returns the learning-agent decisions taken
  void heartbeat(bool force);
  void reregister_if_lost();

  TeardownDeadline teardown_{"worker"};  // first member: destroyed last
  const config::TrainConfig& cfg_;
  const WorkerOptions opt_;
  const std::uint64_t net_;
  std::uint64_t session_;  // a new one when the learner declared the current one lost
  std::uint64_t sessions_ = 1;
  std::unique_ptr<snn::ActorNet<float>> actor_;
  std::unique_ptr<snn::ValueNet<float>> critic_;
  rl::Weights current_;
  CommandInbox inbox_;
  LossNotice loss_;
  transport::Participant participant_;
  transport::DdsWeightSource weights_;
  transport::TrajectoryPublisher traj_;
  transport::Writer<wire::WorkerStatus> status_writer_;
  transport::Reader<wire::ScenarioCommand> cmd_reader_;
  transport::Reader<wire::LearnerStats> stats_reader_;
  Credit credit_;
  rl::RolloutConfig rollout_cfg_;
  std::unique_ptr<rl::RolloutCore> rollout_;
  std::mutex last_status_mu_;
  wire::WorkerStatus last_status_;                   // what --metrics serves (the newest heartbeat)
  std::unique_ptr<metrics::MetricsServer> metrics_;  // its thread reads last_status_ only

  int exit_code_ = 0;
  std::string state_ = "waiting for weights";
  std::int64_t version_ = -1;
  std::uint64_t learner_session_ = 0;
  std::uint64_t last_command_ = 0;
  std::string last_command_error_;
  std::uint64_t seed_;
  ScenarioOverride ov_;
  std::string scenario_id_;
  std::int64_t steps_total_ = 0, episodes_ = 0, goals_window_ = 0, episodes_window_ = 0;
  Clock::time_point last_hb_ = Clock::now() - std::chrono::hours(1);
  std::int64_t steps_at_hb_ = 0;
  double steps_per_s_ = 0, goal_rate_ = 0;
  const Clock::time_point t0_ = Clock::now();
};

rl::Weights weights_shape(const snn::ActorNet<float>& actor, const snn::ValueNet<float>& critic) {
  rl::Weights w;
  w.actor = actor.params();
  w.critic = critic.params();
  return w;
}

std::uint64_t random_worker_session() {
  std::random_device rd;
  return (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
}

transport::TrajectoryPublisherOptions publisher_options(const WorkerOptions& opt, std::uint64_t session,
                                                        std::uint64_t net) {
  transport::TrajectoryPublisherOptions po;
  po.worker_id = opt.worker_id;
  po.worker_session = session;
  po.net_hash = net;
  po.batch_bytes = opt.batch_kib * 1024;
  return po;
}

WorkerService::WorkerService(const config::TrainConfig& cfg, const WorkerOptions& opt)
    : cfg_(cfg),
      opt_(opt),
      net_(rl::net_hash(cfg)),
      session_(random_worker_session()),
      actor_(snn::make_actor<float>(cfg.actor().encoder(), config::actor_config(cfg))),
      critic_(snn::make_critic<float>(cfg.critic().kind(), config::critic_config(cfg))),
      current_(weights_shape(*actor_, *critic_)),
      inbox_(opt.worker_id),
      loss_(session_),
      participant_({opt.domain}, fmt::format("casrl-worker-{}", opt.worker_id)),
      weights_(participant_, current_, net_),
      traj_(participant_, publisher_options(opt, session_, net_)),
      status_writer_(participant_, transport::Topic::kWorkerStatus),
      cmd_reader_(participant_, transport::Topic::kScenarioCommands,
                  [this](wire::ScenarioCommand& c) { inbox_.receive(c); }),
      stats_reader_(participant_, transport::Topic::kLearnerStats,
                    [this](wire::LearnerStats& st) { loss_.receive(st); }),
      credit_(weights_),
      seed_(cfg.seed()),
      scenario_id_(describe(effective_scenario(cfg, 1, ScenarioOverride{}), cfg.seed())) {
  metrics_ = metrics::serve_metrics(opt.metrics, [this](metrics::Exposition& e) {
    transport::FleetSnapshot snap;
    {
      std::lock_guard<std::mutex> lock(last_status_mu_);
      if (last_status_.worker_session() != 0) snap.workers[last_status_.worker_id()] = {last_status_, 0.0, false};
    }
    transport::describe_fleet(snap, e);
  });
}

void WorkerService::heartbeat(bool force) {
  const double dt = seconds_since(last_hb_);
  if (!force && dt < opt_.heartbeat_s) return;
  if (dt < 60) steps_per_s_ = static_cast<double>(steps_total_ - steps_at_hb_) / std::max(1e-9, dt);
  steps_at_hb_ = steps_total_;
  last_hb_ = Clock::now();
  if (episodes_window_ > 0) goal_rate_ = static_cast<double>(goals_window_) / static_cast<double>(episodes_window_);
  goals_window_ = episodes_window_ = 0;
  wire::WorkerStatus st;
  st.worker_id(opt_.worker_id);
  st.worker_session(session_);
  st.state(state_);
  st.scenario_id(scenario_id_);
  st.policy_version(version_);
  st.steps_per_s(steps_per_s_);
  st.steps_total(static_cast<std::uint64_t>(steps_total_));
  st.batches_sent(traj_.batches_sent());
  st.write_failures(traj_.write_failures());
  st.episodes(static_cast<std::uint64_t>(episodes_));
  st.goal_rate(goal_rate_);
  st.last_command_id(last_command_);
  st.last_command_error(last_command_error_);
  st.pid(static_cast<std::int32_t>(getpid()));
  st.host(hostname());
  st.restarts(opt_.restarts);
  st.sessions(sessions_);
  st.send_time_ns(transport::monotonic_ns());
  status_writer_.write(st);
  std::lock_guard<std::mutex> lock(last_status_mu_);
  last_status_ = st;
}

// The learner declared this session lost: start a new one. The pending batch and the environments' unfinished
// segments were collected under the old session and are dropped (the environments restart), so nothing of a lost
// session reaches the learner under the new one.
void WorkerService::reregister_if_lost() {
  const std::uint64_t next = random_worker_session();
  if (!loss_.take(next)) return;
  const std::uint64_t old = session_;
  session_ = next;
  ++sessions_;
  const std::size_t dropped = traj_.new_session(session_);
  rollout_ = std::make_unique<rl::RolloutCore>(rollout_cfg_, *actor_, *critic_);
  if (seed_ != cfg_.seed()) rollout_->set_seed(seed_);  // a scenario command's seed
  set_scenario();
  spdlog::warn("worker {}: the learner declared session {:016x} lost (silent past its timeout: stopped or cut off); "
               "re-registered as session {:016x}, {} pending transitions dropped, environments restarted",
               opt_.worker_id, old, session_, dropped);
  heartbeat(true);
}

bool WorkerService::wait_for_weights() {
  spdlog::info("worker {} (session {:016x}, DDS domain {}): waiting for weights", opt_.worker_id, session_,
               opt_.domain);
  while (!stopping()) {
    if (weights_.fetch(-1, current_)) return true;
    heartbeat(false);
    if (opt_.wait_weights_s > 0 && seconds_since(t0_) > opt_.wait_weights_s) {
      spdlog::error("worker {}: no weights within {:.0f} s (learner running on DDS domain {}?){}", opt_.worker_id,
                    opt_.wait_weights_s, opt_.domain,
                    weights_.rejected() > 0 ? "; rejected: " + weights_.last_error() : std::string());
      exit_code_ = 1;
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

void WorkerService::apply_weights() {
  actor_->params().copy_values_from(current_.actor);
  critic_->params().copy_values_from(current_.critic);
  actor_->params_changed();
  version_ = current_.version;
}

void WorkerService::take_new_weights() {
  if (!weights_.fetch(version_, current_)) return;
  const std::int64_t old = version_;
  apply_weights();
  credit_.new_version();
  if (weights_.latest_session() != learner_session_) {
    learner_session_ = weights_.latest_session();
    spdlog::info("worker {}: new learner session; weights v{} -> v{}", opt_.worker_id, old, version_);
  }
  set_scenario();  // the curriculum follows the version unless a command fixed the agent counts
}

void WorkerService::set_scenario() {
  const sim::ScenarioConfig sc = effective_scenario(cfg_, version_ + 1, ov_);
  rollout_->set_scenario(sc);
  rollout_->set_max_others(sc.max_agents - 1);
  std::string id = describe(sc, seed_);
  if (id != scenario_id_) {
    scenario_id_ = std::move(id);
    traj_.set_scenario_id(scenario_id_);
  }
}

void WorkerService::apply_commands() {
  for (const wire::ScenarioCommand& c : inbox_.take()) {
    if (c.command_id() <= last_command_) continue;  // a resend of what is applied (ids increase)
    const std::string err = transport::check_command(c);
    if (!err.empty()) {
      spdlog::error("worker {}: ignored scenario command {}: {}", opt_.worker_id, c.command_id(), err);
      last_command_ = c.command_id();  // refused once is refused: resends are not logged again
      last_command_error_ = err;
      heartbeat(true);
      continue;
    }
    if (!c.family().empty()) ov_.family = c.family();
    if (c.min_agents() > 0 && c.max_agents() > 0) ov_.agents = std::make_pair(c.min_agents(), c.max_agents());
    if (c.set_mix()) ov_.mix = sim::PolicyMix{c.mix_noncooperative(), c.mix_learning(), c.mix_static()};
    if (c.set_seed()) {
      seed_ = c.seed();
      rollout_->set_seed(seed_);
    }
    set_scenario();
    last_command_ = c.command_id();
    last_command_error_.clear();
    spdlog::info("worker {}: scenario command {} applied: {}", opt_.worker_id, c.command_id(), scenario_id_);
    heartbeat(true);
  }
}

std::int64_t WorkerService::act() {
  state_ = "running";
  const double omega_g = config::schedule_at(cfg_.ppo().omega_g(), version_ + 1);
  credit_.spend(rollout_->step(traj_, omega_g, version_));
  const rl::EpisodeStats es = rollout_->take_stats();
  steps_total_ += es.steps;
  episodes_ += es.agent_episodes;
  episodes_window_ += es.agent_episodes;
  goals_window_ += es.goals;
  traj_.add_outcomes(es);  // with the next batch, for the learner's log and checkpoint
  traj_.tick();
  heartbeat(false);
  return es.steps;
}

int WorkerService::run() {
  if (!wait_for_weights()) return exit_code_;
  apply_weights();
  learner_session_ = weights_.latest_session();
  spdlog::info("worker {}: weights v{} received; acting", opt_.worker_id, version_);
  credit_.first_version();
  rollout_cfg_ = rl::rollout_config(cfg_, version_ + 1, opt_.worker_id);
  if (opt_.num_envs > 0) rollout_cfg_.num_envs = opt_.num_envs;
  rollout_ = std::make_unique<rl::RolloutCore>(rollout_cfg_, *actor_, *critic_);
  set_scenario();
  traj_.set_scenario_id(scenario_id_);
  state_ = "running";

  Progress progress(fmt::format("worker {}", opt_.worker_id), opt_.max_steps, "steps");
  while (!stopping()) {
    if (opt_.max_steps > 0 && steps_total_ >= opt_.max_steps) break;
    reregister_if_lost();
    take_new_weights();
    apply_commands();
    if (traj_.matched() == 0) {
      // No learner: acting would only produce samples nobody takes (and that would be stale on arrival).
      state_ = "waiting for learner";
      heartbeat(false);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    if (!credit_.may_act()) {
      traj_.flush();  // the learner is waiting for this quota
      if (credit_.since_version_s() > credit_.stall_s()) {
        spdlog::warn("worker {}: no weights newer than v{} for {:.1f} s; collecting another quota", opt_.worker_id,
                     version_, credit_.since_version_s());
        credit_.rescue();
        continue;
      }
      state_ = "quota done";
      heartbeat(false);
      // Block (no polling: idle workers must not steal cycles from the learner) until newer weights, the next
      // heartbeat or the rescue deadline; scenario commands wait at most one heartbeat period.
      weights_.wait_newer(version_, std::min(opt_.heartbeat_s,
                                             std::max(0.01, credit_.stall_s() - credit_.since_version_s())));
      continue;
    }
    const std::int64_t steps = act();
    if (opt_.progress) {
      progress.tick(steps, fmt::format("v{} | {:.0f} steps/s | {} batches | {}", version_, steps_per_s_,
                                   traj_.batches_sent(), scenario_id_));
    }
  }
  traj_.flush();
  state_ = "stopping";
  heartbeat(true);
  if (opt_.progress) progress.finish(fmt::format("v{} | {} batches", version_, traj_.batches_sent()));
  spdlog::info("worker {} stopped: {} steps, {} batches ({} write failures), last weights v{}", opt_.worker_id,
               steps_total_, traj_.batches_sent(), traj_.write_failures(), version_);
  return 0;
}

}  // namespace

int run_worker(const config::TrainConfig& cfg, const WorkerOptions& opt) {
  WorkerService service(cfg, opt);
  return service.run();
}

}  // namespace casrl::worker
