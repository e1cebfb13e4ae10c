// The presets: paper (spec widths and constants), cpu (same method, reduced widths), cpu-wide (cpu at twice the
// widths), cpu-wide-tune and cpu-wide-greedy (the later stages of the committed model), tiny (CI smoke training).
#include "config/config.h"

#include <type_traits>

#include "config/config_internal.h"
#include "core/error.h"
#include "snn/config.h"

namespace casrl::config {

namespace pb = google::protobuf;
using detail::join;

namespace {

void add_step(pb::RepeatedPtrField<ScheduleStep>* s, std::int64_t from, double value) {
  auto* e = s->Add();
  e->set_from_update(from);
  e->set_value(value);
}

void set_schedule(pb::RepeatedPtrField<ScheduleStep>* s, std::initializer_list<std::pair<std::int64_t, double>> steps) {
  s->Clear();
  for (const auto& [from, value] : steps) add_step(s, from, value);
}

void set_curriculum(TrainConfig& c, std::initializer_list<std::pair<std::int64_t, int>> stages) {
  c.clear_curriculum();
  for (const auto& [from, n] : stages) {
    auto* e = c.add_curriculum();
    e->set_from_update(from);
    e->set_max_agents(n);
  }
}

// The network widths come from the network library's presets (snn::actor_preset, snn::critic_preset), so that
// each width is written in one place.
void set_actor(TrainConfig& c, const snn::ActorConfig& w) {
  auto* a = c.mutable_actor();
  a->set_encoder("spikegtr_atf");
  a->set_emb(w.emb);
  a->set_heads(w.heads);
  a->set_head_dim(w.head_dim);
  a->set_mlp_hidden(w.mlp_hidden);
  a->set_atf(w.atf);
  a->set_host_hidden(w.host_hidden);
  a->set_fc2(w.fc2);
  a->set_time_steps(w.T);
  a->set_freeze_spike_mlp(w.freeze_spike_mlp);
  a->set_gate_bias(w.gate_bias);
}

void set_critic(TrainConfig& c, const snn::CriticConfig& w) {
  auto* k = c.mutable_critic();
  k->set_kind("gtr_mean");
  k->set_emb(w.emb);
  k->set_heads(w.heads);
  k->set_head_dim(w.head_dim);
  k->set_mlp_hidden(w.mlp_hidden);
  k->set_fc1(w.fc1);
  k->set_fc2(w.fc2);
}

// Every width but the head count (and the actor's host encoder), doubled.
template <class Widths>
Widths twice(Widths w) {
  w.emb *= 2;
  w.head_dim *= 2;
  w.mlp_hidden *= 2;
  w.fc2 *= 2;
  if constexpr (std::is_same_v<Widths, snn::ActorConfig>) {
    w.atf *= 2;
  } else {
    w.fc1 *= 2;
  }
  return w;
}

// Spec §6.5 widths and the §7.1 / §5 / §1.9 constants of the reference training scripts.
TrainConfig paper_preset() {
  TrainConfig c;
  c.set_preset("paper");
  c.set_seed(1);
  set_actor(c, snn::actor_preset("paper"));
  set_critic(c, snn::critic_preset("paper"));
  auto* p = c.mutable_ppo();
  p->set_num_envs(16);
  p->set_t_train(32);
  p->set_memory_size(1024);
  p->set_minibatch_size(0);  // full memory per epoch
  p->set_epochs(10);
  p->set_gamma(0.99);
  p->set_gae_lambda(0.95);
  p->set_clip(0.2);
  p->set_value_coef(1.0);
  set_schedule(p->mutable_entropy(), {{0, 0.02}});
  p->set_max_grad_norm(0.5);
  // Stage 1 steps down at 5000 / 10000 / 20000; stage 2 (from 25000) holds 2e-5.
  set_schedule(p->mutable_lr(), {{0, 2e-4}, {5000, 1e-4}, {10000, 5e-5}, {20000, 2e-5}, {25000, 2e-5}});
  // The reference counter starts at 1 (0.2 for updates 1-199); from_update 0 makes update 0 defined too.
  set_schedule(p->mutable_omega_g(), {{0, 0.2}, {200, 0.08}});
  p->set_adam_beta1(0.9);
  p->set_adam_beta2(0.999);
  p->set_adam_eps(1e-8);
  auto* s = c.mutable_scenario();
  s->set_family("mixed");
  s->set_min_agents(2);
  s->set_p_swap(0.15);
  s->set_p_circle(0.15);
  s->set_min_speed_mps(0.5);
  s->set_max_speed_mps(2.0);
  s->set_min_radius_m(0.2);
  s->set_max_radius_m(0.8);
  s->set_random_heading(true);
  s->mutable_mix()->set_noncooperative(0.05);
  s->mutable_mix()->set_learning(0.90);
  s->mutable_mix()->set_static_agents(0.05);
  auto* w = c.mutable_world();
  w->set_dt_s(0.2);
  w->set_max_time_ratio(2.5);
  w->set_omega_c(0.5);
  set_curriculum(c, {{0, 4}, {25000, 10}});
  c.set_updates(50000);
  c.set_checkpoint_every(1000);
  c.set_threads(2);
  c.set_eval_episodes(0);
  c.set_eval_every(1000);
  return c;
}

// Same method, reduced widths: a starting point for 2-core training (to be tuned and documented, D6).
TrainConfig cpu_preset() {
  TrainConfig c = paper_preset();
  c.set_preset("cpu");
  set_actor(c, snn::actor_preset("cpu"));
  set_critic(c, snn::critic_preset("cpu"));
  // The run behind models/casrl-cpu-stage1.ckpt (docs/results.md): stage 1 (2-4 agents) for the first 5000 updates.
  // models/casrl-cpu-64wide.ckpt continued it into stage 2 with --set ppo.lr=0:3e-4,3000:1e-4,7380:2e-5 from 7380.
  set_schedule(c.mutable_ppo()->mutable_lr(), {{0, 3e-4}, {3000, 1e-4}});
  set_curriculum(c, {{0, 4}, {5000, 10}});
  c.set_updates(10000);
  c.set_checkpoint_every(50);
  c.set_eval_episodes(100);
  c.set_eval_every(100);
  return c;
}

// Arm W in docs/results.md: cpu at twice the widths, which learns the 10-agent stage in a third of the updates the
// 64-wide network needs, at 1.4-3.3x the time per update. Its lr drops once more, to 2e-5, from 7380.
TrainConfig cpu_wide_preset() {
  TrainConfig c = cpu_preset();
  c.set_preset("cpu-wide");
  set_actor(c, twice(snn::actor_preset("cpu")));
  set_critic(c, twice(snn::critic_preset("cpu")));
  add_step(c.mutable_ppo()->mutable_lr(), 7380, 2e-5);
  c.set_checkpoint_every(100);
  return c;
}

// Arm WZ, the second stage of models/casrl-cpu.ckpt: a cpu-wide checkpoint continued (--init-from) at a fifth of its
// final lr, with N drawn uniformly per agent-step rather than per scenario. At lr 2e-5 validation scores swing by
// about +-10 between snapshots; here they stay within a few points of the start, drifting slowly up
// (docs/results.md, sessions 14 and 20).
TrainConfig cpu_wide_tune_preset() {
  TrainConfig c = cpu_wide_preset();
  c.set_preset("cpu-wide-tune");
  set_schedule(c.mutable_ppo()->mutable_lr(), {{0, 4e-6}});
  c.mutable_scenario()->set_agent_count_exponent(1.0);
  return c;
}

// Arm GL in docs/results.md (session 25), the last stage of models/casrl-cpu.ckpt: cpu-wide-tune at cpu-wide's final
// lr, with the learning agents of 30 % of the scenarios acting with the arg-max, as in Table I, and trained on it.
// Against the same run without them, the stand-offs at N = 2-3 that greedy evaluation runs into become rarer.
TrainConfig cpu_wide_greedy_preset() {
  TrainConfig c = cpu_wide_tune_preset();
  c.set_preset("cpu-wide-greedy");
  set_schedule(c.mutable_ppo()->mutable_lr(), {{0, 2e-5}});
  c.mutable_scenario()->set_greedy_learning_share(0.3);
  return c;
}

// About a minute of training in CI: exercises every code path, learns nothing useful.
TrainConfig tiny_preset() {
  TrainConfig c = paper_preset();
  c.set_preset("tiny");
  snn::ActorConfig a;
  a.emb = a.mlp_hidden = a.atf = a.fc2 = 16;
  a.heads = 2;
  a.head_dim = a.host_hidden = 8;
  set_actor(c, a);
  snn::CriticConfig k;
  k.emb = k.mlp_hidden = k.fc1 = 16;
  k.heads = 2;
  k.head_dim = k.fc2 = 8;
  set_critic(c, k);
  auto* p = c.mutable_ppo();
  p->set_num_envs(8);
  p->set_t_train(16);
  p->set_memory_size(256);
  p->set_epochs(4);
  set_schedule(p->mutable_lr(), {{0, 1e-3}});
  c.mutable_scenario()->set_min_agents(2);
  set_curriculum(c, {{0, 2}});
  c.set_updates(60);
  c.set_checkpoint_every(20);
  c.set_threads(1);
  c.set_eval_episodes(0);
  c.set_eval_every(20);
  return c;
}

}  // namespace

std::vector<std::string> preset_names() {
  return {"paper", "cpu", "cpu-wide", "cpu-wide-tune", "cpu-wide-greedy", "tiny"};
}

std::string preset_choices() { return join(preset_names(), " | "); }

TrainConfig preset(const std::string& name) {
  if (name == "paper") return paper_preset();
  if (name == "cpu") return cpu_preset();
  if (name == "cpu-wide") return cpu_wide_preset();
  if (name == "cpu-wide-tune") return cpu_wide_tune_preset();
  if (name == "cpu-wide-greedy") return cpu_wide_greedy_preset();
  if (name == "tiny") return tiny_preset();
  throw UsageError("unknown preset '" + name + "' (available: " + join(preset_names()) + ")");
}

}  // namespace casrl::config
