#include "rl/trainer.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>

#include "config/checkpoint.h"
#include "config/config.h"
#include "config/train_log.h"
#include "rl/log_columns.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/progress.h"
#include "rl/learner_core.h"
#include "rl/session.h"
#include "rl/snn_policy.h"
#include "sim/policy.h"

namespace casrl::rl {

namespace fs = std::filesystem;

namespace {

constexpr std::uint64_t kEvalStream = 13;

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

EvalResult evaluate_fixed(snn::ActorNet<float>& actor, const config::TrainConfig& cfg, int episodes,
                          std::int64_t update) {
  EvalResult out;
  sim::WorldConfig wc = config::world_config(cfg);
  wc.end_when_all_agents_done = true;
  sim::ScenarioConfig sc = config::scenario_config(cfg, config::max_agents_at(cfg, update));
  sc.mix = sim::PolicyMix{0.0, 1.0, 0.0};  // every agent runs the policy under test
  SnnPolicyOptions po;
  po.greedy = true;
  po.norm = sim::NormPrecision::kTrain;
  po.max_others = config::max_agents_at(cfg, update) - 1;
  SnnPolicy policy(actor, po);
  const double omega_g = config::schedule_at(cfg.ppo().omega_g(), update);
  sim::Stepper stepper;
  double reward = 0;
  std::int64_t goals = 0, collisions = 0, timeouts = 0;
  for (int e = 0; e < episodes; ++e) {
    // Independent of training: the same episodes for every update and every run with this seed.
    SplitMix64 rng = make_stream(cfg.seed(), {kEvalStream, static_cast<std::uint64_t>(e)});
    const sim::Scenario s = sim::generate_training_scenario(sc, rng);
    sim::World w(wc);
    w.reset(s.agents);
    std::vector<sim::Policy*> pol(s.agents.size(), &policy);
    while (!w.game_over()) {
      stepper.step(w, pol, omega_g);
      for (double r : w.rewards()) reward += r;
    }
    for (const sim::Agent& a : w.agents()) {
      ++out.agent_episodes;
      goals += a.at_goal ? 1 : 0;
      collisions += (!a.at_goal && a.in_collision) ? 1 : 0;
      timeouts += (!a.at_goal && !a.in_collision) ? 1 : 0;
    }
  }
  const double n = out.agent_episodes > 0 ? static_cast<double>(out.agent_episodes) : 1.0;
  out.goal_rate = static_cast<double>(goals) / n;
  out.collision_rate = static_cast<double>(collisions) / n;
  out.timeout_rate = static_cast<double>(timeouts) / n;
  out.mean_reward = reward / n;
  return out;
}

struct Trainer::Impl {
  config::TrainConfig cfg;  // the invocation's; after build()/load_checkpoint() the session's
  TrainOptions opt;
  LearnerSession s;  // core, update counter, running stats, earlier sessions' wall time
  // The rollout acts with its own copy of the networks, refreshed through the WeightSource after every update
  // (as a DDS worker will); the learner's networks are never touched by acting.
  std::unique_ptr<snn::ActorNet<float>> rollout_actor;
  std::unique_ptr<snn::ValueNet<float>> rollout_critic;
  Weights rollout_weights;
  std::int64_t rollout_version = -1;
  std::unique_ptr<RolloutCore> rollout;
  std::unique_ptr<ReplayMemory> memory;
  InProcessWeights weights;

  void save_checkpoint(const Checkpointer& to, double wall_s) {
    config::Checkpoint ck = s.checkpoint(wall_s);
    ck.set_rollout_state(rollout->save_state());
    to.write(ck);
  }

  void load_checkpoint(const fs::path& path) {
    const config::Checkpoint ck = config::read_checkpoint(path);
    s = LearnerSession::resume(ck, cfg, path.string());
    cfg = s.cfg;
    build_acting();
    try {
      rollout->load_state(ck.rollout_state());
    } catch (const InputError& e) {
      // A checkpoint of an older build whose in-progress episodes this build cannot read: everything that
      // defines the run (networks, Adam, counters, schedules, streams) carried over above; episodes restart.
      spdlog::warn("{}: {}; the in-progress episodes start afresh", path.string(), e.what());
      rollout = std::make_unique<RolloutCore>(rollout_config(cfg, s.update + 1), *rollout_actor, *rollout_critic);
    }
  }

  void init_from_checkpoint(const fs::path& path) {
    s = LearnerSession::init_from(config::read_checkpoint(path), cfg, path.string());
    build_acting();
  }

  void build() {
    s = LearnerSession::fresh(cfg);
    build_acting();
  }

  // The rollout side (its own networks, synced from the learner's), the memory.
  void build_acting() {
    memory = std::make_unique<ReplayMemory>(static_cast<std::size_t>(cfg.ppo().memory_size()));
    rollout_actor = snn::make_actor<float>(cfg.actor().encoder(), config::actor_config(cfg));
    rollout_critic = snn::make_critic<float>(cfg.critic().kind(), config::critic_config(cfg));
    rollout_weights = Weights{};
    rollout_version = -1;
    publish_and_sync();
    rollout = std::make_unique<RolloutCore>(rollout_config(cfg, s.update + 1), *rollout_actor, *rollout_critic);
  }

  // Publishes the learner's weights as version `update` and brings the rollout's copy up to date.
  void publish_and_sync() {
    weights.publish(s.update, s.core->actor().params(), s.core->critic().params());
    if (weights.fetch(rollout_version, rollout_weights)) {
      rollout_version = rollout_weights.version;
      rollout_actor->params().copy_values_from(rollout_weights.actor);
      rollout_critic->params().copy_values_from(rollout_weights.critic);
      rollout_actor->params_changed();
    }
  }
};

Trainer::Trainer(config::TrainConfig cfg, TrainOptions opt) : impl_(std::make_unique<Impl>()) {
  config::validate(cfg);
  impl_->cfg = std::move(cfg);
  impl_->opt = std::move(opt);
}

Trainer::~Trainer() = default;

TrainSummary Trainer::run() {
  Impl& m = *impl_;
  const RunFolderLock run_lock(m.opt.run_dir);  // before anything in the folder is read, moved or removed
  const fs::path ckpt = m.opt.run_dir / kCheckpointName;
  const fs::path log_path = m.opt.run_dir / "train_log.csv";
  if (m.opt.updates >= 0) m.cfg.set_updates(m.opt.updates);
  if (m.opt.resume) {
    if (!fs::exists(ckpt)) throw InputError("--resume: no checkpoint at " + ckpt.string());
    m.load_checkpoint(ckpt);
    spdlog::info("resumed from {} at update {}", ckpt.string(), m.s.update);
  } else {
    if (fs::exists(ckpt)) {
      throw UsageError("run folder " + m.opt.run_dir.string() +
                       " already holds a checkpoint; use --resume or another --run-dir");
    }
    if (m.opt.init_from.empty()) {
      m.build();
    } else {
      m.init_from_checkpoint(m.opt.init_from);
      spdlog::info("initialised from {} at update {} (this run's configuration)", m.opt.init_from.string(),
                   m.s.update);
    }
  }
  prepare_run_folder(m.opt.run_dir, m.cfg);
  spdlog::info("configuration (hash {}):\n{}", config::hash_string(config::config_hash(m.cfg)), config::to_text(m.cfg));
  const Checkpointer checkpointer(ckpt, m.cfg.checkpoint_every());
  checkpointer.remove_partial_writes();
  std::unique_ptr<ValidationSelector> selector;
  if (!m.opt.select.val_dir.empty()) {
    selector = std::make_unique<ValidationSelector>(m.opt.select, m.opt.run_dir, m.cfg.threads(),
                                                    m.opt.resume ? std::optional<std::int64_t>(m.s.update)
                                                                 : std::nullopt);
  }
  // Opened at the first row: its spike_<layer> columns come from the first update's statistics.
  std::unique_ptr<config::CsvLog> log;
  const std::int64_t resumed_at = m.s.update;  // rows of later updates in the log are about to be redone

  const std::int64_t target = m.cfg.updates() > 0 ? m.cfg.updates() : std::numeric_limits<std::int64_t>::max();
  if (m.s.update >= target) {
    spdlog::warn("nothing to train: the run is at update {}, at or past this run's length of {} updates (pass "
                 "--updates above {} to continue)",
                 m.s.update, target, m.s.update);
  }
  const auto t0 = Clock::now();
  Progress progress("train",
                    target == std::numeric_limits<std::int64_t>::max() ? 0 : std::max<std::int64_t>(0, target - m.s.update),
                    "updates");
  TrainSummary summary;
  const int eval_eps = m.cfg.eval_episodes();
  if (eval_eps > 0) {
    const EvalResult e = evaluate_fixed(m.s.core->actor(), m.cfg, eval_eps, m.s.update + 1);
    summary.eval_goal_rate_first = e.goal_rate;
    summary.eval_reward_first = e.mean_reward;
    summary.eval_goal_rate_last = e.goal_rate;
    summary.eval_reward_last = e.mean_reward;
  }
  int max_agents = config::max_agents_at(m.cfg, m.s.update + 1);
  while (m.s.update < target) {
    if (m.opt.stop != nullptr && m.opt.stop->load()) break;
    if (m.opt.minutes > 0 && seconds_since(t0) > 60.0 * m.opt.minutes) break;
    const std::int64_t u = m.s.update + 1;  // the update being collected for (the reference counts from 1)
    const int ma = config::max_agents_at(m.cfg, u);
    if (ma != max_agents) {
      max_agents = ma;
      m.rollout->set_scenario(config::scenario_config(m.cfg, ma));
      m.rollout->set_max_others(ma - 1);
      spdlog::info("curriculum: up to {} agents from update {}", ma, u);
    }
    const double omega_g = config::schedule_at(m.cfg.ppo().omega_g(), u);
    const auto tc = Clock::now();
    std::int64_t collected = 0;
    while (!m.memory->full()) collected += m.rollout->step(*m.memory, omega_g, m.rollout_version);
    const double collect_s = seconds_since(tc);
    const auto tu = Clock::now();
    const double lr = config::schedule_at(m.cfg.ppo().lr(), u);
    const UpdateStats us = m.s.core->update(*m.memory, u);
    const double update_s = seconds_since(tu);
    m.memory->clear();
    m.s.update = u;
    m.publish_and_sync();
    const EpisodeStats es = m.rollout->take_stats();
    m.s.stats.set_samples(m.s.stats.samples() + collected);
    m.s.stats.set_episodes(m.s.stats.episodes() + es.agent_episodes);
    m.s.stats.set_goals(m.s.stats.goals() + es.goals);
    m.s.stats.set_collisions(m.s.stats.collisions() + es.collisions);
    m.s.stats.set_timeouts(m.s.stats.timeouts() + es.timeouts);
    double eval_goal = NAN, eval_reward = NAN;
    if (eval_eps > 0 && m.cfg.eval_every() > 0 && m.s.update % m.cfg.eval_every() == 0) {
      const EvalResult e = evaluate_fixed(m.s.core->actor(), m.cfg, eval_eps, m.s.update);
      eval_goal = e.goal_rate;
      eval_reward = e.mean_reward;
      summary.eval_goal_rate_last = e.goal_rate;
      summary.eval_reward_last = e.mean_reward;
    }
    // Telemetry row.
    const double sps = static_cast<double>(collected) / std::max(1e-9, collect_s + update_s);
    if (!log) {
      std::vector<std::string> cols = config::train_log_columns();
      for (const auto& sp : us.spikes) cols.push_back("spike_" + sp.layer);
      log = std::make_unique<config::CsvLog>(log_path, std::move(cols), m.opt.resume,
                                             m.opt.resume ? std::optional<std::int64_t>(resumed_at) : std::nullopt);
    }
    config::CsvRow row = log->new_row();
    row.set("update", fmt::format("{}", m.s.update))
        .set("samples", fmt::format("{}", m.s.stats.samples()))
        .set("samples_per_s", fmt::format("{:.1f}", sps))
        .set("clip_frac", fmt::format("{:.4f}", us.clip_frac))
        .set("grad_norm", fmt::format("{:.6g}", us.grad_norm))
        .set("lr", fmt::format("{:.3g}", lr))
        .set("omega_g", fmt::format("{:.3g}", omega_g))
        .set("max_agents", fmt::format("{}", max_agents))
        .set("collect_s", fmt::format("{:.4f}", collect_s))
        .set("update_s", fmt::format("{:.4f}", update_s));
    set_episode_columns(row, es);
    set_loss_columns(row, us);
    set_eval_columns(row, eval_goal, eval_reward);
    for (const auto& sp : us.spikes) row.set("spike_" + sp.layer, fmt::format("{:.4f}", sp.rate()));
    log->row(row);
    if (m.opt.progress) {
      const std::string time_left =
          m.opt.minutes > 0 ? " | time limit in " + format_duration(60.0 * m.opt.minutes - seconds_since(t0)) : "";
      progress.tick(1, fmt::format("update {} | {:.0f} samples/s | goal {:.2f} coll {:.2f} timeout {:.2f} | "
                                   "reward {:.3f}{}{}",
                                   m.s.update, sps, es.goal_rate(), es.collision_rate(), es.timeout_rate(),
                                   es.mean_reward(),
                                   std::isnan(eval_goal) ? std::string() : fmt::format(" | eval goal {:.2f}", eval_goal),
                                   time_left));
    }
    // A selection row is always behind a checkpoint of its update, so a resume never redoes a selected update.
    const bool select_now = selector && selector->due(m.s.update);
    if (checkpointer.due(m.s.update) || select_now) m.save_checkpoint(checkpointer, seconds_since(t0));
    if (select_now) {
      const ValidationScore vs = selector->evaluate(m.s.core->actor(), m.cfg, m.s.update, m.s.stats.samples());
      if (vs.best) m.save_checkpoint(Checkpointer(selector->best_path(), 0), seconds_since(t0));
    }
  }
  log.reset();
  if (eval_eps > 0) {
    const EvalResult e = evaluate_fixed(m.s.core->actor(), m.cfg, eval_eps, std::max<std::int64_t>(1, m.s.update));
    summary.eval_goal_rate_last = e.goal_rate;
    summary.eval_reward_last = e.mean_reward;
  }
  // Always leave a checkpoint of the final state (also after Ctrl-C); a resume that trained nothing leaves the
  // stored one untouched.
  if (!m.opt.resume || m.s.update != resumed_at) m.save_checkpoint(checkpointer, seconds_since(t0));
  if (m.opt.progress) progress.finish(fmt::format("update {}", m.s.update));
  summary.updates = m.s.update;
  summary.samples = m.s.stats.samples();
  summary.wall_s = seconds_since(t0);
  summary.checkpoint = ckpt;
  spdlog::info("checkpoint {} (update {})", ckpt.string(), m.s.update);
  return summary;
}

LoadedActor load_actor(const fs::path& path) {
  const config::Checkpoint ck = config::read_checkpoint(path);
  LoadedActor out;
  out.config = ck.config();
  out.update = ck.update();
  out.actor = snn::make_actor<float>(out.config.actor().encoder(), config::actor_config(out.config));
  config::unpack_params(ck.actor(), out.actor->params(), path.string() + " actor");
  out.actor->params_changed();
  return out;
}

}  // namespace casrl::rl
