#include "worker_service.h"

#include <casrl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <deque>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

#include "config/config.h"
#include "core/error.h"
#include "core/progress.h"
#include "rl/learner_core.h"
#include "rl/rollout.h"
#include "snn/net.h"
#include "transport/channels.h"
#include "transport/codec.h"
#include "transport/dds.h"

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

int run_worker(const config::TrainConfig& cfg, const WorkerOptions& opt) {
  const std::uint64_t net = rl::net_hash(cfg);
  std::random_device rd;
  const std::uint64_t session = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  auto actor = snn::make_actor<float>(cfg.actor().encoder(), config::actor_config(cfg));
  auto critic = snn::make_critic<float>(cfg.critic().kind(), config::critic_config(cfg));
  rl::Weights shape;
  shape.actor = actor->params();
  shape.critic = critic->params();
  rl::Weights current = shape;

  transport::Participant participant({opt.domain}, fmt::format("casrl-worker-{}", opt.worker_id));
  transport::DdsWeightSource weights(participant, shape, net);
  transport::TrajectoryPublisherOptions po;
  po.worker_id = opt.worker_id;
  po.worker_session = session;
  po.net_hash = net;
  po.batch_bytes = opt.batch_kib * 1024;
  transport::TrajectoryPublisher traj(participant, po);
  transport::Writer<wire::WorkerStatus> status_writer(participant, transport::Topic::kWorkerStatus);
  std::mutex cmd_mu;
  std::deque<wire::ScenarioCommand> commands;
  transport::Reader<wire::ScenarioCommand> cmd_reader(
      participant, transport::Topic::kScenarioCommands, [&](wire::ScenarioCommand& c) {
        if (c.worker_id() != opt.worker_id && c.worker_id() != 0xFFFFFFFFU) return;
        std::lock_guard<std::mutex> lock(cmd_mu);
        commands.push_back(c);
      });

  std::string state = "waiting for weights";
  std::int64_t version = -1;
  std::uint64_t learner_session = 0;
  std::uint64_t last_command = 0;
  std::string last_command_error;
  std::uint64_t seed = cfg.seed();
  ScenarioOverride ov;
  std::string scenario_id = describe(effective_scenario(cfg, 1, ov), seed);
  std::int64_t steps_total = 0, episodes = 0, goals_window = 0, episodes_window = 0;
  auto last_hb = Clock::now() - std::chrono::hours(1);
  std::int64_t steps_at_hb = 0;
  double steps_per_s = 0, goal_rate = 0;
  const auto t0 = Clock::now();

  auto heartbeat = [&](bool force) {
    const double dt = seconds_since(last_hb);
    if (!force && dt < opt.heartbeat_s) return;
    if (dt < 60) steps_per_s = static_cast<double>(steps_total - steps_at_hb) / std::max(1e-9, dt);
    steps_at_hb = steps_total;
    last_hb = Clock::now();
    if (episodes_window > 0) goal_rate = static_cast<double>(goals_window) / static_cast<double>(episodes_window);
    goals_window = episodes_window = 0;
    wire::WorkerStatus st;
    st.worker_id(opt.worker_id);
    st.worker_session(session);
    st.state(state);
    st.scenario_id(scenario_id);
    st.policy_version(version);
    st.steps_per_s(steps_per_s);
    st.steps_total(static_cast<std::uint64_t>(steps_total));
    st.batches_sent(traj.batches_sent());
    st.write_failures(traj.write_failures());
    st.episodes(static_cast<std::uint64_t>(episodes));
    st.goal_rate(goal_rate);
    st.last_command_id(last_command);
    st.last_command_error(last_command_error);
    st.pid(static_cast<std::int32_t>(getpid()));
    st.host(hostname());
    st.send_time_ns(transport::monotonic_ns());
    status_writer.write(st);
  };
  auto stopping = [&] { return opt.stop != nullptr && opt.stop->load(); };

  spdlog::info("worker {} (session {:016x}, DDS domain {}): waiting for weights", opt.worker_id, session, opt.domain);
  while (!stopping()) {
    if (weights.fetch(-1, current)) break;
    heartbeat(false);
    if (opt.wait_weights_s > 0 && seconds_since(t0) > opt.wait_weights_s) {
      spdlog::error("worker {}: no weights within {:.0f} s (learner running on DDS domain {}?){}", opt.worker_id,
                    opt.wait_weights_s, opt.domain,
                    weights.rejected() > 0 ? "; rejected: " + weights.last_error() : std::string());
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (stopping()) return 0;
  auto apply_weights = [&] {
    actor->params().copy_values_from(current.actor);
    critic->params().copy_values_from(current.critic);
    actor->params_changed();
    version = current.version;
  };
  apply_weights();
  learner_session = weights.latest_session();
  spdlog::info("worker {}: weights v{} received; acting", opt.worker_id, version);

  // Flow control (wire::PolicyWeights): each version sets the credit to its quota (the learner already subtracts
  // any surplus it holds, so a worker carries no debt: segments end in bursts and overshoot); the worker acts while
  // credit > -prefetch (transitions). Rescue: with no new weights for a while (a lost worker's share missing, say),
  // another quota is granted so the fleet cannot stall.
  std::int64_t credit = 0;
  auto last_version_time = Clock::now();
  double version_interval_s = 1.0;  // running mean
  auto grant = [&](bool new_version) {
    if (weights.quota() == transport::kUnlimitedQuota) return;
    const std::int64_t q = weights.quota();
    credit = new_version ? q : credit + std::max<std::int64_t>(q, 256);
  };
  grant(true);
  auto may_act = [&] {
    if (weights.quota() == transport::kUnlimitedQuota) return true;
    return credit > -static_cast<std::int64_t>(weights.prefetch());
  };

  rl::RolloutConfig rc = rl::rollout_config(cfg, version + 1, opt.worker_id);
  if (opt.num_envs > 0) rc.num_envs = opt.num_envs;
  rl::RolloutCore rollout(rc, *actor, *critic);
  auto set_scenario = [&] {
    const sim::ScenarioConfig sc = effective_scenario(cfg, version + 1, ov);
    rollout.set_scenario(sc);
    rollout.set_max_others(sc.max_agents - 1);
    std::string id = describe(sc, seed);
    if (id != scenario_id) {
      scenario_id = std::move(id);
      traj.set_scenario_id(scenario_id);
    }
  };
  set_scenario();
  traj.set_scenario_id(scenario_id);
  state = "running";

  Progress progress(fmt::format("worker {}", opt.worker_id), opt.max_steps, "steps");
  while (!stopping()) {
    if (opt.max_steps > 0 && steps_total >= opt.max_steps) break;
    if (weights.fetch(version, current)) {
      const std::int64_t old = version;
      apply_weights();
      grant(true);
      const double dt = seconds_since(last_version_time);
      version_interval_s = 0.8 * version_interval_s + 0.2 * dt;
      last_version_time = Clock::now();
      if (weights.latest_session() != learner_session) {
        learner_session = weights.latest_session();
        spdlog::info("worker {}: new learner session; weights v{} -> v{}", opt.worker_id, old, version);
      }
      set_scenario();  // the curriculum follows the version unless a command fixed the agent counts
    }
    {
      std::deque<wire::ScenarioCommand> todo;
      {
        std::lock_guard<std::mutex> lock(cmd_mu);
        todo.swap(commands);
      }
      for (const wire::ScenarioCommand& c : todo) {
        if (c.command_id() <= last_command) continue;  // a resend of what is applied (ids increase)
        const std::string err = transport::check_command(c);
        if (!err.empty()) {
          spdlog::error("worker {}: ignored scenario command {}: {}", opt.worker_id, c.command_id(), err);
          last_command = c.command_id();  // refused once is refused: resends are not logged again
          last_command_error = err;
          heartbeat(true);
          continue;
        }
        if (!c.family().empty()) ov.family = c.family();
        if (c.min_agents() > 0 && c.max_agents() > 0) ov.agents = std::make_pair(c.min_agents(), c.max_agents());
        if (c.set_mix()) ov.mix = sim::PolicyMix{c.mix_noncooperative(), c.mix_learning(), c.mix_static()};
        if (c.set_seed()) {
          seed = c.seed();
          rollout.set_seed(seed);
        }
        set_scenario();
        last_command = c.command_id();
        last_command_error.clear();
        spdlog::info("worker {}: scenario command {} applied: {}", opt.worker_id, c.command_id(), scenario_id);
        heartbeat(true);
      }
    }
    if (traj.matched() == 0) {
      // No learner: acting would only produce samples nobody takes (and that would be stale on arrival).
      state = "waiting for learner";
      heartbeat(false);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    if (!may_act()) {
      traj.flush();  // the learner is waiting for this quota
      const double stall_s = std::max(1.0, 2.0 * version_interval_s);
      if (seconds_since(last_version_time) > stall_s) {
        spdlog::warn("worker {}: no weights newer than v{} for {:.1f} s; collecting another quota", opt.worker_id,
                     version, seconds_since(last_version_time));
        grant(false);
        last_version_time = Clock::now();
        continue;
      }
      state = "quota done";
      heartbeat(false);
      // Block (no polling: idle workers must not steal cycles from the learner) until newer weights, the next
      // heartbeat or the rescue deadline; scenario commands wait at most one heartbeat period.
      weights.wait_newer(version, std::min(opt.heartbeat_s, std::max(0.01, stall_s - seconds_since(last_version_time))));
      continue;
    }
    state = "running";
    const double omega_g = config::schedule_at(cfg.ppo().omega_g(), version + 1);
    credit -= rollout.step(traj, omega_g, version);
    const rl::EpisodeStats es = rollout.take_stats();
    steps_total += es.steps;
    episodes += es.agent_episodes;
    episodes_window += es.agent_episodes;
    goals_window += es.goals;
    traj.tick();
    heartbeat(false);
    if (opt.progress) {
      progress.tick(es.steps, fmt::format("v{} | {:.0f} steps/s | {} batches | {}", version, steps_per_s,
                                          traj.batches_sent(), scenario_id));
    }
  }
  traj.flush();
  state = "stopping";
  heartbeat(true);
  if (opt.progress) progress.finish(fmt::format("v{} | {} batches", version, traj.batches_sent()));
  spdlog::info("worker {} stopped: {} steps, {} batches ({} write failures), last weights v{}", opt.worker_id,
               steps_total, traj.batches_sent(), traj.write_failures(), version);
  return 0;
}

}  // namespace casrl::worker
