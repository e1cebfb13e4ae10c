#include "snn/actor.h"

#include "core/error.h"
#include "snn/blocks/blocks.h"

namespace casrl::snn {

using detail::Mat;

// SpikeGTr trunk -> ATF (sum over the valid agents, bias n times) -> spiking head H (snn/blocks/nets.h).
template <class S>
struct Actor<S>::Cache {
  blocks::SpikeGtrNet<S> net;
  bool valid = false;
};

std::vector<std::string> actor_param_names(const ActorConfig& cfg) {
  Actor<double> a(cfg);
  std::vector<std::string> names;
  for (const auto& p : a.params().all()) names.push_back(p.name);
  return names;
}

template <class S>
Actor<S>::Actor(const ActorConfig& cfg) : cfg_(cfg), cache_(std::make_unique<Cache>()) {
  validate(cfg_);
  cache_->net.add_params(ps_, cfg, "actor.atf", blocks::Pool::kAtf);
}

template <class S>
Actor<S>::~Actor() = default;
template <class S>
Actor<S>::Actor(Actor&&) noexcept = default;
template <class S>
Actor<S>& Actor<S>::operator=(Actor&&) noexcept = default;

template <class S>
void Actor<S>::forward(const Batch<S>& batch, std::vector<S>& logits) {
  batch.check("actor input");
  cache_->net.forward(ps_, batch, logits);
  cache_->valid = true;
}

template <class S>
void Actor<S>::backward(const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
  Cache& c = *cache_;
  if (!c.valid) throw Error("Actor::backward called without a forward pass");
  const std::size_t want = blocks::uz(c.net.lay.B) * blocks::uz(cfg_.n_actions);
  if (dlogits.size() != want) {
    throw Error("Actor::backward: dlogits has " + std::to_string(dlogits.size()) + " values, expected B*K = " +
                std::to_string(want));
  }
  c.net.backward(ps_, dlogits, dhost, dother);
}

template <class S>
std::vector<LayerSpikes> Actor<S>::spike_counts() const {
  return cache_->valid ? cache_->net.counts("atf") : std::vector<LayerSpikes>{};
}

template <class S>
std::vector<S> Actor<S>::intermediate(const std::string& name, int t, int n_max) const {
  const Cache& c = *cache_;
  if (!c.valid) throw Error("Actor::intermediate called without a forward pass");
  if (t < 0 || t >= cfg_.T) throw Error("Actor::intermediate: step " + std::to_string(t) + " out of range");
  using blocks::uz;
  const blocks::Layout& lay = c.net.lay;
  if (n_max < lay.N_max) throw Error("Actor::intermediate: n_max " + std::to_string(n_max) + " below a sample's length");
  const int B = lay.B, N = n_max, P = lay.P, H = cfg_.heads;
  auto per_position = [&](const Mat<S>& m) {
    const auto F = static_cast<std::size_t>(m.rows());
    std::vector<S> out(uz(B) * uz(N) * F, S(0));
    for (int b = 0; b < B; ++b) {
      for (int i = 0; i < lay.len[uz(b)]; ++i) {
        const auto col = m.col(static_cast<Eigen::Index>(t) * P + lay.col(b, i));
        for (std::size_t f = 0; f < F; ++f) out[(uz(b) * uz(N) + uz(i)) * F + f] = col(static_cast<Eigen::Index>(f));
      }
    }
    return out;
  };
  auto per_sample = [&](const Mat<S>& m) {
    const auto F = static_cast<std::size_t>(m.rows());
    std::vector<S> out(uz(B) * F);
    for (int b = 0; b < B; ++b) {
      for (std::size_t f = 0; f < F; ++f) out[uz(b) * F + f] = m(static_cast<Eigen::Index>(f), static_cast<Eigen::Index>(t) * B + b);
    }
    return out;
  };
  const auto& tr = c.net.trunk;
  if (name == "emb") return per_position(tr.e_s);
  if (name == "kv") return per_position(tr.kv_s);
  if (name == "q") return per_position(tr.q_s);
  if (name == "a1") return per_position(tr.a1_s);
  if (name == "o1") return per_position(tr.g1.o);
  if (name == "m1") return per_position(tr.m1_s);
  if (name == "m2") return per_position(tr.m2_s);
  if (name == "o2") return per_position(tr.g2.o);
  if (name == "atf_cur") return per_sample(c.net.pool.cur);
  if (name == "atf") return per_sample(c.net.head.a_s);
  if (name == "host") return per_sample(c.net.head.h_s);
  if (name == "fc2") return per_sample(c.net.head.f_s);
  if (name == "out_v") return per_sample(c.net.head.out_v);
  if (name == "att") {
    std::vector<S> out(uz(B) * uz(H) * uz(N) * uz(N), S(0));
    for (int b = 0; b < B; ++b) {
      const int n = lay.len[uz(b)];
      for (int h = 0; h < H; ++h) {
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j <= i; ++j) out[((uz(b) * uz(H) + uz(h)) * uz(N) + uz(i)) * uz(N) + uz(j)] = tr.att.spike(t, b, h, i, j, n);
        }
      }
    }
    return out;
  }
  throw Error("Actor::intermediate: unknown layer " + name);
}

template class Actor<float>;
template class Actor<double>;

}  // namespace casrl::snn
