// Validation: every key in range, names the key and the allowed range.
#include "config/config.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "config/config_internal.h"
#include "core/error.h"
#include "snn/net.h"

namespace casrl::config {

namespace pb = google::protobuf;
using detail::join;
using detail::num;

namespace {

// ---- validation ----

void require_positive(const std::string& key, std::int64_t v) {
  if (v <= 0) throw UsageError(key + " = " + std::to_string(v) + " must be > 0");
}
void require_at_least(const std::string& key, std::int64_t v, std::int64_t lo) {
  if (v < lo) throw UsageError(key + " = " + std::to_string(v) + " must be >= " + std::to_string(lo));
}
// Range check with open / closed ends, printed in interval notation.
void require_range(const std::string& key, double v, double lo, bool lo_open, double hi, bool hi_open) {
  const bool ok = (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  if (!ok) {
    const std::string hi_s = std::isinf(hi) ? "inf" : num(hi);
    throw UsageError(key + " = " + num(v) + " is out of range " + (lo_open ? "(" : "[") + num(lo) + ", " + hi_s +
                     (hi_open || std::isinf(hi) ? ")" : "]"));
  }
}
constexpr double kInf = std::numeric_limits<double>::infinity();

// Every double of the message tree must be finite; names the first offender by its dotted key.
void require_finite(const pb::Message& m, const std::string& prefix) {
  const auto* r = m.GetReflection();
  std::vector<const pb::FieldDescriptor*> fields;
  r->ListFields(m, &fields);
  for (const auto* f : fields) {
    const std::string key = prefix.empty() ? f->name() : prefix + "." + f->name();
    using FD = pb::FieldDescriptor;
    if (f->is_repeated()) {
      for (int i = 0; i < r->FieldSize(m, f); ++i) {
        const std::string k = key + "[" + std::to_string(i) + "]";
        if (f->cpp_type() == FD::CPPTYPE_MESSAGE) require_finite(r->GetRepeatedMessage(m, f, i), k);
        if (f->cpp_type() == FD::CPPTYPE_DOUBLE && !std::isfinite(r->GetRepeatedDouble(m, f, i))) {
          throw UsageError(k + " = " + num(r->GetRepeatedDouble(m, f, i)) + " is not a finite number");
        }
      }
    } else if (f->cpp_type() == FD::CPPTYPE_MESSAGE) {
      require_finite(r->GetMessage(m, f), key);
    } else if (f->cpp_type() == FD::CPPTYPE_DOUBLE && !std::isfinite(r->GetDouble(m, f))) {
      throw UsageError(key + " = " + num(r->GetDouble(m, f)) + " is not a finite number");
    }
  }
}

template <class Steps>
void require_steps_ordered(const std::string& key, const Steps& steps) {
  if (steps.empty()) throw UsageError(key + " is empty (needs at least one step from update 0)");
  if (steps[0].from_update() != 0) {
    throw UsageError(key + "[0].from_update = " + std::to_string(steps[0].from_update()) + " must be 0");
  }
  for (int i = 1; i < steps.size(); ++i) {
    if (steps[i].from_update() <= steps[i - 1].from_update()) {
      throw UsageError(key + "[" + std::to_string(i) + "].from_update = " + std::to_string(steps[i].from_update()) +
                       " must be greater than the previous step's " + std::to_string(steps[i - 1].from_update()));
    }
  }
}

void require_known(const std::string& key, const std::string& v, const std::vector<std::string>& known) {
  if (std::find(known.begin(), known.end(), v) == known.end()) {
    throw UsageError(key + " = '" + v + "' is not known (available: " + join(known) + ")");
  }
}

}  // namespace

void validate(const TrainConfig& c) {
  require_finite(c, "");
  const auto& a = c.actor();
  require_known("actor.encoder", a.encoder(), snn::actor_encoders());
  require_positive("actor.emb", a.emb());
  require_positive("actor.heads", a.heads());
  require_positive("actor.head_dim", a.head_dim());
  require_positive("actor.mlp_hidden", a.mlp_hidden());
  require_positive("actor.atf", a.atf());
  require_positive("actor.host_hidden", a.host_hidden());
  require_positive("actor.fc2", a.fc2());
  require_positive("actor.time_steps", a.time_steps());
  const auto& k = c.critic();
  require_known("critic.kind", k.kind(), snn::critic_kinds());
  require_positive("critic.emb", k.emb());
  require_positive("critic.heads", k.heads());
  require_positive("critic.head_dim", k.head_dim());
  require_positive("critic.mlp_hidden", k.mlp_hidden());
  require_positive("critic.fc1", k.fc1());
  require_positive("critic.fc2", k.fc2());

  const auto& p = c.ppo();
  require_positive("ppo.num_envs", p.num_envs());
  require_positive("ppo.t_train", p.t_train());
  require_positive("ppo.memory_size", p.memory_size());
  require_at_least("ppo.minibatch_size", p.minibatch_size(), 0);
  if (p.minibatch_size() > p.memory_size()) {
    throw UsageError("ppo.minibatch_size = " + std::to_string(p.minibatch_size()) + " exceeds ppo.memory_size = " +
                     std::to_string(p.memory_size()) + " (0 means the whole memory)");
  }
  require_positive("ppo.epochs", p.epochs());
  require_range("ppo.gamma", p.gamma(), 0, true, 1, false);
  require_range("ppo.gae_lambda", p.gae_lambda(), 0, false, 1, false);
  require_range("ppo.clip", p.clip(), 0, true, kInf, true);
  require_range("ppo.value_coef", p.value_coef(), 0, false, kInf, true);
  if (p.has_entropy_coef()) {
    throw UsageError("ppo.entropy_coef is set but was not folded into ppo.entropy (a bug: call fold_entropy_coef)");
  }
  require_range("ppo.max_grad_norm", p.max_grad_norm(), 0, true, kInf, true);
  require_range("ppo.adam_beta1", p.adam_beta1(), 0, false, 1, true);
  require_range("ppo.adam_beta2", p.adam_beta2(), 0, false, 1, true);
  require_range("ppo.adam_eps", p.adam_eps(), 0, true, kInf, true);
  require_steps_ordered("ppo.lr", p.lr());
  for (int i = 0; i < p.lr_size(); ++i) {
    require_range("ppo.lr[" + std::to_string(i) + "].value", p.lr(i).value(), 0, true, kInf, true);
  }
  require_steps_ordered("ppo.entropy", p.entropy());
  for (int i = 0; i < p.entropy_size(); ++i) {
    require_range("ppo.entropy[" + std::to_string(i) + "].value", p.entropy(i).value(), 0, false, kInf, true);
  }
  require_steps_ordered("ppo.omega_g", p.omega_g());
  for (int i = 0; i < p.omega_g_size(); ++i) {
    require_range("ppo.omega_g[" + std::to_string(i) + "].value", p.omega_g(i).value(), 0, false, kInf, true);
  }

  const auto& s = c.scenario();
  try {
    sim::parse_family(s.family());
  } catch (const UsageError&) {
    throw UsageError("scenario.family = '" + s.family() + "' is not known (available: mixed, random, circle, swap)");
  }
  require_at_least("scenario.min_agents", s.min_agents(), 2);
  require_range("scenario.agent_count_exponent", s.agent_count_exponent(), -4, false, 4, false);
  require_range("scenario.greedy_learning_share", s.greedy_learning_share(), 0, false, 1, false);
  require_range("scenario.p_swap", s.p_swap(), 0, false, 1, false);
  require_range("scenario.p_circle", s.p_circle(), 0, false, 1, false);
  require_range("scenario.p_swap + scenario.p_circle", s.p_swap() + s.p_circle(), 0, false, 1, false);
  require_range("scenario.min_speed_mps", s.min_speed_mps(), 0, true, kInf, true);
  require_range("scenario.min_radius_m", s.min_radius_m(), 0, true, kInf, true);
  if (s.max_speed_mps() < s.min_speed_mps() || !std::isfinite(s.max_speed_mps())) {
    throw UsageError("scenario.max_speed_mps = " + num(s.max_speed_mps()) + " must be >= scenario.min_speed_mps = " +
                     num(s.min_speed_mps()));
  }
  if (s.max_radius_m() < s.min_radius_m()) {
    throw UsageError("scenario.max_radius_m = " + num(s.max_radius_m()) + " must be >= scenario.min_radius_m = " +
                     num(s.min_radius_m()));
  }
  require_range("scenario.mix.noncooperative", s.mix().noncooperative(), 0, false, 1, false);
  require_range("scenario.mix.learning", s.mix().learning(), 0, false, 1, false);
  require_range("scenario.mix.static_agents", s.mix().static_agents(), 0, false, 1, false);
  require_range("scenario.mix.greedy", s.mix().greedy(), 0, false, 1, false);
  if (s.mix().noncooperative() + s.mix().learning() + s.mix().static_agents() + s.mix().greedy() <= 0) {
    throw UsageError("scenario.mix: the probabilities are all 0");
  }

  const auto& w = c.world();
  require_range("world.dt_s", w.dt_s(), 0, true, kInf, true);
  require_range("world.max_time_ratio", w.max_time_ratio(), 0, true, kInf, true);
  require_range("world.omega_c", w.omega_c(), 0, false, kInf, true);

  require_steps_ordered("curriculum", c.curriculum());
  for (int i = 0; i < c.curriculum_size(); ++i) {
    const int n = c.curriculum(i).max_agents();
    if (n < s.min_agents()) {
      throw UsageError("curriculum[" + std::to_string(i) + "].max_agents = " + std::to_string(n) +
                       " must be >= scenario.min_agents = " + std::to_string(s.min_agents()));
    }
  }
  require_at_least("updates", c.updates(), 0);
  require_at_least("checkpoint_every", c.checkpoint_every(), 0);
  require_positive("threads", c.threads());
  require_at_least("eval_episodes", c.eval_episodes(), 0);
  if (c.eval_episodes() > 0) require_positive("eval_every", c.eval_every());
}

}  // namespace casrl::config
