#include "rl/learner.h"

#include <algorithm>
#include <cmath>
#include <numeric>


namespace casrl::rl {

struct Learner::Replica {
  std::unique_ptr<snn::ActorNet<float>> actor;
  std::unique_ptr<snn::ValueNet<float>> critic;
  UpdateStats acc;
};

Learner::Learner(snn::ActorNet<float>& actor, snn::ValueNet<float>& critic, const PpoParams& params, int threads,
                 const std::string& encoder, const snn::ActorConfig& actor_cfg, const std::string& critic_kind,
                 const snn::CriticConfig& critic_cfg)
    : actor_(actor),
      critic_(critic),
      p_(params),
      adam_(1e-4, params.adam_beta1, params.adam_beta2, params.adam_eps) {
  pool_ = std::make_unique<WorkerPool>(std::max(1, threads));
  part_batches_.resize(static_cast<std::size_t>(std::max(1, threads)));
  for (int t = 1; t < threads; ++t) {
    auto r = std::make_unique<Replica>();
    r->actor = snn::make_actor<float>(encoder, actor_cfg);
    r->critic = snn::make_critic<float>(critic_kind, critic_cfg);
    replicas_.push_back(std::move(r));
  }
}

Learner::~Learner() = default;

std::vector<std::size_t> Learner::split_by_cost(const ReplayMemory& memory, const std::vector<std::size_t>& idx,
                                                std::size_t b0, std::size_t b1, std::size_t parts) {
  // A sample costs about its positions (the trunk) plus one (the head): split [b0, b1) into `parts` contiguous
  // runs of about equal cost, so that the threads finish together. Deterministic: depends on idx and n only.
  std::vector<std::size_t> cuts{b0};
  if (parts <= 1 || b1 - b0 < 2) {
    cuts.push_back(b1);
    return cuts;
  }
  double total = 0;
  for (std::size_t k = b0; k < b1; ++k) total += 1.0 + static_cast<double>(memory.data()[idx[k]].n);
  double acc = 0;
  std::size_t part = 1;
  for (std::size_t k = b0; k < b1 && part < parts; ++k) {
    acc += 1.0 + static_cast<double>(memory.data()[idx[k]].n);
    if (acc >= total * static_cast<double>(part) / static_cast<double>(parts)) {
      if (k + 1 > cuts.back() && k + 1 < b1) cuts.push_back(k + 1);
      ++part;
    }
  }
  cuts.push_back(b1);
  return cuts;
}

void Learner::grad_part(snn::ActorNet<float>& actor, snn::ValueNet<float>& critic, const ReplayMemory& memory,
                        const std::vector<std::size_t>& idx, std::size_t begin, std::size_t end, std::size_t total,
                        double adv_mean, double adv_std, double entropy_coef, snn::Batch<float>& batch,
                        UpdateStats& acc) {
  // The part's samples, gathered from the memory straight into the networks' packed input.
  batch.clear();
  std::vector<int> actions;
  std::vector<float> old_logp, adv, ret;
  for (std::size_t k = begin; k < end; ++k) {
    const Transition& t = memory.data()[idx[k]];
    batch.add(t.host.data(), t.n, t.other.data());
    actions.push_back(t.action);
    old_logp.push_back(t.logp);
    adv.push_back(static_cast<float>((static_cast<double>(t.adv) - adv_mean) / adv_std));
    ret.push_back(t.ret);
  }
  std::vector<float> logits, value;
  actor.forward(batch, logits);
  critic.forward(batch, value);
  snn::PpoCoefs coefs{p_.clip, p_.value_coef, entropy_coef};
  snn::PpoResult<float> res = snn::ppo_objective(logits, actor.n_actions(), actions, old_logp, adv, ret, value, coefs);
  // ppo_objective averages over its own rows; weight this part by its share of the batch.
  const auto share = static_cast<float>(static_cast<double>(end - begin) / static_cast<double>(total));
  for (float& g : res.grad_logits) g *= share;
  for (float& g : res.grad_value) g *= share;
  actor.backward(res.grad_logits);
  critic.backward(res.grad_value);
  const double w = static_cast<double>(share);
  acc.policy_loss += w * static_cast<double>(res.policy_loss);
  acc.value_loss += w * static_cast<double>(res.value_loss);
  acc.entropy += w * static_cast<double>(res.entropy);
  acc.total_loss += w * static_cast<double>(res.total);
  const int k = actor.n_actions();
  const std::vector<float> logp = snn::log_softmax(logits, k);
  double kl = 0, clipped = 0;
  for (std::size_t r = 0; r < actions.size(); ++r) {
    kl += static_cast<double>(old_logp[r] - logp[r * static_cast<std::size_t>(k) + static_cast<std::size_t>(actions[r])]);
    clipped += std::abs(static_cast<double>(res.ratio[r]) - 1.0) > p_.clip ? 1.0 : 0.0;
  }
  acc.approx_kl += kl / static_cast<double>(total);
  acc.clip_frac += clipped / static_cast<double>(total);
}

UpdateStats Learner::update(const ReplayMemory& memory, const UpdateRates& rates, SplitMix64& rng) {
  UpdateStats out;
  const std::size_t n = memory.size();
  out.samples = static_cast<std::int64_t>(n);
  if (n == 0) return out;
  // Advantage statistics once, over the whole memory (population std).
  double mean = 0;
  for (const Transition& t : memory.data()) mean += static_cast<double>(t.adv);
  mean /= static_cast<double>(n);
  double var = 0;
  for (const Transition& t : memory.data()) var += (static_cast<double>(t.adv) - mean) * (static_cast<double>(t.adv) - mean);
  double stdev = std::sqrt(var / static_cast<double>(n));
  if (!(stdev > 0)) stdev = 1.0;  // all advantages equal: nothing to normalise by
  out.adv_mean = mean;
  out.adv_std = stdev;
  adam_.set_lr(rates.lr);
  const std::size_t mb = p_.minibatch_size > 0 ? std::min<std::size_t>(n, static_cast<std::size_t>(p_.minibatch_size)) : n;
  std::vector<std::size_t> idx(n);
  std::vector<snn::ParamSet<float>*> sets = {&actor_.params(), &critic_.params()};
  int opt_steps = 0;
  for (int epoch = 0; epoch < p_.epochs; ++epoch) {
    std::iota(idx.begin(), idx.end(), 0);
    for (std::size_t i = n; i > 1; --i) {  // Fisher-Yates with the learner's stream
      const auto j = static_cast<std::size_t>(rng.uniform_int(0, static_cast<std::int64_t>(i) - 1));
      std::swap(idx[i - 1], idx[j]);
    }
    for (std::size_t b0 = 0; b0 < n; b0 += mb) {
      const std::size_t b1 = std::min(n, b0 + mb);
      const std::size_t total = b1 - b0;
      actor_.params().zero_grad();
      critic_.params().zero_grad();
      UpdateStats step_acc;
      const std::vector<std::size_t> cuts = split_by_cost(memory, idx, b0, b1, 1 + replicas_.size());
      const int parts = static_cast<int>(cuts.size()) - 1;
      for (int r = 1; r < parts; ++r) {
        Replica& rep = *replicas_[static_cast<std::size_t>(r - 1)];
        rep.actor->params().copy_values_from(actor_.params());
        rep.critic->params().copy_values_from(critic_.params());
        rep.actor->params().zero_grad();
        rep.critic->params().zero_grad();
        rep.acc = UpdateStats{};
      }
      pool_->run(parts, [&](int r) {
        const std::size_t s0 = cuts[static_cast<std::size_t>(r)], s1 = cuts[static_cast<std::size_t>(r) + 1];
        if (r == 0) {
          grad_part(actor_, critic_, memory, idx, s0, s1, total, mean, stdev, rates.entropy_coef, part_batches_[0],
                    step_acc);
        } else {
          Replica& rep = *replicas_[static_cast<std::size_t>(r - 1)];
          grad_part(*rep.actor, *rep.critic, memory, idx, s0, s1, total, mean, stdev, rates.entropy_coef,
                    part_batches_[static_cast<std::size_t>(r)], rep.acc);
        }
      });
      for (int r = 1; r < parts; ++r) {
        const Replica* rep = replicas_[static_cast<std::size_t>(r - 1)].get();
        // Sum the replicas' gradients into the main networks.
        auto add = [](snn::ParamSet<float>& dst, const snn::ParamSet<float>& src) {
          for (std::size_t i = 0; i < dst.size(); ++i) {
            auto& g = dst[i].grad;
            const auto& h = src[i].grad;
            for (std::size_t k = 0; k < g.size(); ++k) g[k] += h[k];
          }
        };
        add(actor_.params(), rep->actor->params());
        add(critic_.params(), rep->critic->params());
        step_acc.policy_loss += rep->acc.policy_loss;
        step_acc.value_loss += rep->acc.value_loss;
        step_acc.entropy += rep->acc.entropy;
        step_acc.total_loss += rep->acc.total_loss;
        step_acc.approx_kl += rep->acc.approx_kl;
        step_acc.clip_frac += rep->acc.clip_frac;
      }
      out.grad_norm += snn::clip_grad_norm(sets, p_.max_grad_norm);
      adam_.step(sets);
      actor_.params_changed();
      ++opt_steps;
      out.policy_loss += step_acc.policy_loss;
      out.value_loss += step_acc.value_loss;
      out.entropy += step_acc.entropy;
      out.total_loss += step_acc.total_loss;
      out.approx_kl += step_acc.approx_kl;
      out.clip_frac += step_acc.clip_frac;
    }
  }
  const double k = opt_steps > 0 ? static_cast<double>(opt_steps) : 1.0;
  out.policy_loss /= k;
  out.value_loss /= k;
  out.entropy /= k;
  out.total_loss /= k;
  out.approx_kl /= k;
  out.clip_frac /= k;
  out.grad_norm /= k;
  out.spikes = actor_.spike_counts();
  return out;
}

}  // namespace casrl::rl
