#include "snn/ppo.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace casrl::snn {

template <class S>
std::vector<S> log_softmax(const std::vector<S>& logits, int K) {
  std::vector<S> out(logits.size());
  const std::size_t B = logits.size() / static_cast<std::size_t>(K);
  for (std::size_t b = 0; b < B; ++b) {
    const S* z = logits.data() + b * static_cast<std::size_t>(K);
    S mx = z[0];
    for (int k = 1; k < K; ++k) mx = std::max(mx, z[k]);
    S sum = S(0);
    for (int k = 0; k < K; ++k) sum += std::exp(z[k] - mx);
    const S lse = std::log(sum);
    for (int k = 0; k < K; ++k) out[b * static_cast<std::size_t>(K) + static_cast<std::size_t>(k)] = z[k] - mx - lse;
  }
  return out;
}

template <class S>
std::vector<S> softmax(const std::vector<S>& logits, int K) {
  std::vector<S> out(logits.size());
  const std::size_t B = logits.size() / static_cast<std::size_t>(K);
  for (std::size_t b = 0; b < B; ++b) {
    const S* z = logits.data() + b * static_cast<std::size_t>(K);
    S* p = out.data() + b * static_cast<std::size_t>(K);
    S mx = z[0];
    for (int k = 1; k < K; ++k) mx = std::max(mx, z[k]);
    S sum = S(0);
    for (int k = 0; k < K; ++k) {
      p[k] = std::exp(z[k] - mx);
      sum += p[k];
    }
    for (int k = 0; k < K; ++k) p[k] /= sum;
  }
  return out;
}

template <class S>
std::vector<S> entropy(const std::vector<S>& logits, int K) {
  const auto lp = log_softmax(logits, K);
  const std::size_t B = logits.size() / static_cast<std::size_t>(K);
  std::vector<S> h(B, S(0));
  for (std::size_t b = 0; b < B; ++b) {
    for (int k = 0; k < K; ++k) {
      const S l = lp[b * static_cast<std::size_t>(K) + static_cast<std::size_t>(k)];
      h[b] -= std::exp(l) * l;
    }
  }
  return h;
}

template <class S>
int sample_categorical(const S* probs, int K, SplitMix64& rng) {
  const double u = rng.uniform();
  double cum = 0.0;
  int last = 0;
  for (int k = 0; k < K; ++k) {
    if (probs[k] <= S(0)) continue;
    last = k;
    cum += static_cast<double>(probs[k]);
    if (u < cum) return k;
  }
  return last;  // rounding left u above the total
}

template <class S>
int argmax(const S* v, int K) {
  int best = 0;
  for (int k = 1; k < K; ++k) {
    if (v[k] > v[best]) best = k;
  }
  return best;
}

template <class S>
PpoResult<S> ppo_objective(const std::vector<S>& logits, int K, const std::vector<int>& actions,
                           const std::vector<S>& old_logp, const std::vector<S>& adv, const std::vector<S>& ret,
                           const std::vector<S>& value, const PpoCoefs& coefs) {
  const std::size_t B = actions.size();
  if (logits.size() != B * static_cast<std::size_t>(K) || old_logp.size() != B || adv.size() != B || ret.size() != B ||
      value.size() != B) {
    throw Error("ppo_objective: inconsistent batch sizes");
  }
  const auto lp = log_softmax(logits, K);
  PpoResult<S> r;
  r.ratio.resize(B);
  r.grad_logits.assign(B * static_cast<std::size_t>(K), S(0));
  r.grad_value.assign(B, S(0));
  const S invB = S(1) / static_cast<S>(B);
  const S lo = static_cast<S>(1.0 - coefs.clip), hi = static_cast<S>(1.0 + coefs.clip);
  const S vc = static_cast<S>(coefs.value_coef), ec = static_cast<S>(coefs.entropy_coef);
  S pl = S(0), vl = S(0), ent = S(0);
  for (std::size_t b = 0; b < B; ++b) {
    const int a = actions[b];
    if (a < 0 || a >= K) throw Error("ppo_objective: action " + std::to_string(a) + " out of range");
    const S* l = lp.data() + b * static_cast<std::size_t>(K);
    S* g = r.grad_logits.data() + b * static_cast<std::size_t>(K);
    const S ratio = std::exp(l[a] - old_logp[b]);
    r.ratio[b] = ratio;
    const S A = adv[b];
    const S s1 = ratio * A;
    const S clamped = std::clamp(ratio, lo, hi);
    const S s2 = clamped * A;
    pl -= std::min(s1, s2);
    // d(-min)/d ratio: through s1 if it is the smaller, else through the clamp (zero outside the range).
    S dratio;
    if (s1 < s2) {
      dratio = -A;
    } else if (s2 < s1) {
      dratio = (ratio >= lo && ratio <= hi) ? -A : S(0);
    } else {
      dratio = (ratio >= lo && ratio <= hi) ? -A : -A * S(0.5);  // tie: torch splits the gradient evenly
    }
    const S dlogp_a = dratio * ratio * invB;
    S h = S(0);
    for (int k = 0; k < K; ++k) h -= std::exp(l[k]) * l[k];
    ent += h;
    for (int k = 0; k < K; ++k) {
      const S p = std::exp(l[k]);
      // d logp_a / d z_k = [k == a] - p_k;  d H / d z_k = -p_k (l_k + H).
      g[k] = dlogp_a * ((k == a ? S(1) : S(0)) - p) - ec * invB * (-p * (l[k] + h));
    }
    const S d = value[b] - ret[b];
    vl += d * d;
    r.grad_value[b] = vc * S(2) * d * invB;
  }
  r.policy_loss = pl * invB;
  r.value_loss = vl * invB;
  r.entropy = ent * invB;
  r.total = r.policy_loss + vc * r.value_loss - ec * r.entropy;
  return r;
}

template <class S>
void Adam<S>::step(const std::vector<ParamSet<S>*>& sets) {
  ++t_;
  const double bc1 = 1.0 - std::pow(b1_, static_cast<double>(t_));
  const double bc2 = 1.0 - std::pow(b2_, static_cast<double>(t_));
  const S step_size = static_cast<S>(lr_ / bc1);
  const S sqrt_bc2 = static_cast<S>(std::sqrt(bc2));
  const S b1 = static_cast<S>(b1_), b2 = static_cast<S>(b2_), eps = static_cast<S>(eps_);
  std::size_t k = 0;
  for (auto* set : sets) {
    for (auto& p : set->all()) {
      if (!p.trainable) continue;
      if (k >= m_.size()) {
        m_.emplace_back(p.size(), S(0));
        v_.emplace_back(p.size(), S(0));
      }
      auto& m = m_[k];
      auto& v = v_[k];
      if (m.size() != p.size()) throw Error("Adam: parameter " + p.name + " changed size between steps");
      for (std::size_t i = 0; i < p.size(); ++i) {
        const S g = p.grad[i];
        m[i] = b1 * m[i] + (S(1) - b1) * g;
        v[i] = b2 * v[i] + (S(1) - b2) * g * g;
        const S denom = std::sqrt(v[i]) / sqrt_bc2 + eps;
        p.value[i] -= step_size * m[i] / denom;
      }
      ++k;
    }
  }
}

template <class S>
double clip_grad_norm(const std::vector<ParamSet<S>*>& sets, double max_norm) {
  double sq = 0.0;
  for (auto* set : sets) {
    for (const auto& p : set->all()) {
      if (!p.trainable) continue;
      for (S g : p.grad) sq += static_cast<double>(g) * static_cast<double>(g);
    }
  }
  const double norm = std::sqrt(sq);
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0) {
    const S c = static_cast<S>(coef);
    for (auto* set : sets) {
      for (auto& p : set->all()) {
        if (!p.trainable) continue;
        for (S& g : p.grad) g *= c;
      }
    }
  }
  return norm;
}

#define CASRL_SNN_PPO_INST(S)                                                                                     \
  template std::vector<S> log_softmax(const std::vector<S>&, int);                                                \
  template std::vector<S> softmax(const std::vector<S>&, int);                                                    \
  template std::vector<S> entropy(const std::vector<S>&, int);                                                    \
  template int sample_categorical(const S*, int, SplitMix64&);                                                    \
  template int argmax(const S*, int);                                                                             \
  template PpoResult<S> ppo_objective(const std::vector<S>&, int, const std::vector<int>&, const std::vector<S>&, \
                                      const std::vector<S>&, const std::vector<S>&, const std::vector<S>&,        \
                                      const PpoCoefs&);                                                           \
  template class Adam<S>;                                                                                         \
  template double clip_grad_norm(const std::vector<ParamSet<S>*>&, double);
CASRL_SNN_PPO_INST(float)
CASRL_SNN_PPO_INST(double)
#undef CASRL_SNN_PPO_INST

}  // namespace casrl::snn
