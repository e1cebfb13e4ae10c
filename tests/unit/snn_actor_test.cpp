#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>

#include "core/rng.h"
#include "snn/actor.h"
#include "snn/critic.h"
#include "snn/fast_actor.h"
#include "snn/ppo.h"
#include "snn_test_util.h"
#include "../support/tiny_nets.h"

using casrl::SplitMix64;
using casrl::snn::Actor;
using casrl::snn::ActorConfig;
using casrl::snn::Batch;

namespace {

ActorConfig small_config() { return casrl::testing::small_gated_actor(); }

// Random dL/dlogits.
std::vector<double> random_dlogits(SplitMix64& rng, int n) {
  std::vector<double> g(static_cast<std::size_t>(n));
  for (auto& v : g) v = rng.uniform(-1.0, 1.0);
  return g;
}

}  // namespace

TEST_CASE("snn: actor parameter names and shapes follow the fixture order", "[snn][actor]") {
  const auto cfg = casrl::snn::actor_preset("paper");
  Actor<float> a(cfg);
  const auto& ps = a.params();
  REQUIRE(ps.size() == 34);
  CHECK(ps[0].name == "actor.enc.embed.weight");
  CHECK(ps[0].shape == std::vector<int>{512, 7});
  CHECK(ps.at("actor.enc.kv.weight").shape == std::vector<int>{2048, 512});
  CHECK(ps.at("actor.fc2.weight").shape == std::vector<int>{256, 544});
  CHECK(ps[ps.size() - 1].name == "actor.out.bias");
  // Spec §6.5: 5,656,758 registered incl. 11 unused logstd, + 525,312 SpikeMLP.
  CHECK(ps.count() == 5656758 - 11 + 525312);
}

TEST_CASE("snn: default init is PyTorch-like and reproducible", "[snn][actor]") {
  const auto cfg = casrl::snn::actor_preset("cpu");
  Actor<float> a(cfg), b(cfg);
  SplitMix64 r1(5), r2(5);
  a.init(r1);
  b.init(r2);
  for (std::size_t i = 0; i < a.params().size(); ++i) CHECK(a.params()[i].value == b.params()[i].value);
  for (float v : a.params().at("actor.enc.gate1.bg").value) CHECK(v == 2.0F);
  const float bound = 1.0F / std::sqrt(static_cast<float>(cfg.emb));
  for (float v : a.params().at("actor.enc.kv.weight").value) REQUIRE(std::abs(v) <= bound);
  const float hb = 0.5F;  // host layer fan_in 4
  for (float v : a.params().at("actor.host.bias").value) REQUIRE(std::abs(v) <= hb);
}

TEST_CASE("snn: actor input gradients come back in the batch's row order, each sample's as if alone", "[snn][actor]") {
  const auto cfg = small_config();
  Actor<double> a(cfg);
  SplitMix64 rng(11);
  a.init(rng);
  const auto batch = snn_test::random_batch<double>(rng, 5, 6);
  std::vector<double> l1, dh1, do1;
  const auto dl = random_dlogits(rng, 5 * cfg.n_actions);
  a.forward(batch, l1);
  a.params().zero_grad();
  a.backward(dl, &dh1, &do1);
  REQUIRE(do1.size() == batch.other.size());
  REQUIRE(dh1.size() == batch.host.size());
  for (int b = 0; b < 5; ++b) {
    const auto one = snn_test::slice(batch, b, 1);
    std::vector<double> l, dh, dother;
    a.forward(one, l);
    a.params().zero_grad();
    const auto K = static_cast<std::ptrdiff_t>(cfg.n_actions);
    a.backward(std::vector<double>(dl.begin() + b * K, dl.begin() + (b + 1) * K), &dh, &dother);
    const auto off = static_cast<std::size_t>(batch.offsets[static_cast<std::size_t>(b)]) * 7;
    REQUIRE(dother.size() == one.other.size());
    for (std::size_t k = 0; k < dother.size(); ++k) CHECK(dother[k] == Approx(do1[off + k]).margin(1e-12));
    for (std::size_t k = 0; k < 4; ++k) CHECK(dh[k] == Approx(dh1[static_cast<std::size_t>(b) * 4 + k]).margin(1e-12));
  }
  // Non-trivial: some input gradient is nonzero.
  double s = 0;
  for (double v : do1) s += std::abs(v);
  CHECK(s > 0.0);
}

TEST_CASE("snn: a sample's logits do not depend on the rest of the batch", "[snn][actor]") {
  const auto cfg = small_config();
  Actor<double> a(cfg);
  SplitMix64 rng(12);
  a.init(rng);
  const auto batch = snn_test::random_batch<double>(rng, 6, 5);
  std::vector<double> all;
  a.forward(batch, all);
  for (int b = 0; b < 6; ++b) {
    const auto one = snn_test::slice(batch, b, 1);
    std::vector<double> l;
    a.forward(one, l);
    for (int k = 0; k < cfg.n_actions; ++k)
      CHECK(l[static_cast<std::size_t>(k)] ==
            Approx(all[static_cast<std::size_t>(b * cfg.n_actions + k)]).margin(1e-12));
  }
}

TEST_CASE("snn: freeze_spike_mlp marks only mlp1/mlp2 untrainable and still computes their gradients", "[snn][actor]") {
  auto cfg = small_config();
  cfg.freeze_spike_mlp = true;
  Actor<double> a(cfg);
  SplitMix64 rng(13);
  a.init(rng);
  for (const auto& p : a.params().all()) {
    const bool mlp = p.name.find(".mlp1.") != std::string::npos || p.name.find(".mlp2.") != std::string::npos;
    CHECK(p.trainable == !mlp);
  }
  const auto batch = snn_test::random_batch<double>(rng, 4, 4);
  std::vector<double> l;
  a.forward(batch, l);
  a.params().zero_grad();
  a.backward(random_dlogits(rng, 4 * cfg.n_actions));
  auto before = a.params().at("actor.enc.mlp1.weight").value;
  casrl::snn::Adam<double> adam(1e-2);
  std::vector<casrl::snn::ParamSet<double>*> sets{&a.params()};
  adam.step(sets);
  CHECK(a.params().at("actor.enc.mlp1.weight").value == before);
  CHECK(a.params().at("actor.atf.weight").value != Actor<double>(cfg).params().at("actor.atf.weight").value);
}

TEST_CASE("snn: spike counts cover every layer with consistent slots", "[snn][actor]") {
  const auto cfg = small_config();
  Actor<float> a(cfg);
  SplitMix64 rng(14);
  a.init(rng);
  const auto batch = snn_test::random_batch<float>(rng, 3, 4);
  std::vector<float> l;
  a.forward(batch, l);
  const auto counts = a.spike_counts();
  REQUIRE(counts.size() == 18);
  const int P = batch.positions();
  for (const auto& c : counts) {
    CHECK(c.count >= 0);
    CHECK(c.count <= c.slots);
    if (c.layer == "emb") CHECK(c.slots == static_cast<std::int64_t>(cfg.T) * P * cfg.emb);
    if (c.layer == "att") CHECK(c.rate() == 1.0);  // the attention map is the causal mask
    if (c.layer == "fc2") CHECK(c.slots == static_cast<std::int64_t>(cfg.T) * 3 * cfg.fc2);
  }
}

TEST_CASE("snn: fast path gives the training forward's probabilities", "[snn][actor][fast]") {
  using Mode = casrl::snn::FastActor::Mode;
  for (const auto& cfg : {small_config(), casrl::snn::actor_preset("cpu")}) {
    for (std::uint64_t seed : {21ULL, 22ULL, 23ULL}) {
      for (Mode mode : {Mode::kSparse, Mode::kDense, Mode::kAuto}) {
        Actor<float> a(cfg);
        SplitMix64 rng(seed);
        a.init(rng);
        casrl::snn::FastActor fast(cfg, mode);
        fast.load(a.params());
        for (int rep = 0; rep < 3; ++rep) {
          const auto batch = snn_test::random_batch<float>(rng, 7, 9);
          std::vector<float> logits, pf;
          a.forward(batch, logits);
          const auto pt = casrl::snn::softmax(logits, cfg.n_actions);
          fast.probs(batch, pf);
          REQUIRE(pf.size() == pt.size());
          for (int b = 0; b < batch.B; ++b) {
            const float* x = pt.data() + b * cfg.n_actions;
            const float* y = pf.data() + b * cfg.n_actions;
            CHECK(casrl::snn::argmax(x, cfg.n_actions) == casrl::snn::argmax(y, cfg.n_actions));
            for (int k = 0; k < cfg.n_actions; ++k) REQUIRE(std::abs(x[k] - y[k]) <= 1e-6F);
          }
        }
      }
    }
  }
}

TEST_CASE("snn: samples without other agents get a zero ATF current, T = 1 works", "[snn][actor]") {
  auto cfg = small_config();
  cfg.T = 1;
  Actor<double> a(cfg);
  SplitMix64 rng(15);
  a.init(rng);
  Batch<double> batch;
  for (int n : {0, 2, 0}) {
    const auto slot = batch.add(n);
    for (double& v : slot.host) v = rng.uniform(-1.5, 1.5);
    for (double& v : slot.other) v = rng.uniform(-2.0, 2.0);
  }
  std::vector<double> l, dh, dother;
  a.forward(batch, l);
  for (double v : l) REQUIRE(std::isfinite(v));
  const auto cur = a.intermediate("atf_cur", 0, 3);
  for (int k = 0; k < cfg.atf; ++k) {
    CHECK(cur[static_cast<std::size_t>(k)] == 0.0);
    CHECK(cur[static_cast<std::size_t>(2 * cfg.atf + k)] == 0.0);
  }
  a.params().zero_grad();
  a.backward(random_dlogits(rng, 3 * cfg.n_actions), &dh, &dother);
  CHECK(dother.size() == 2 * 7);  // the rows of sample 1, the only ones there are
  CHECK_THROWS(a.intermediate("nope", 0, 3));
  CHECK_THROWS(a.intermediate("emb", 1, 3));
  CHECK_THROWS(a.intermediate("emb", 0, 1));  // a padding width below a sample's length
}

TEST_CASE("snn: surrogate gradients train the actor and critic in float (Adam + clipping)", "[snn][actor][train]") {
  const auto cfg = small_config();
  casrl::snn::CriticConfig ccfg;
  ccfg.emb = 16;
  ccfg.heads = 2;
  ccfg.head_dim = 8;
  ccfg.mlp_hidden = 16;
  ccfg.fc1 = 16;
  ccfg.fc2 = 8;
  Actor<float> a(cfg);
  casrl::snn::Critic<float> c(ccfg);
  SplitMix64 rng(16);
  a.init(rng);
  c.init(rng);
  const auto batch = snn_test::random_batch<float>(rng, 16, 5);
  std::vector<int> target(16);
  std::vector<float> ret(16);
  for (int b = 0; b < 16; ++b) {
    target[static_cast<std::size_t>(b)] = static_cast<int>(rng.uniform_int(0, cfg.n_actions - 1));
    ret[static_cast<std::size_t>(b)] = static_cast<float>(rng.uniform(-1.0, 1.0));
  }
  casrl::snn::Adam<float> adam(3e-3);
  std::vector<casrl::snn::ParamSet<float>*> sets{&a.params(), &c.params()};
  auto losses = [&](bool step) {
    std::vector<float> logits, value;
    a.forward(batch, logits);
    c.forward(batch, value);
    const auto lp = casrl::snn::log_softmax(logits, cfg.n_actions);
    const auto p = casrl::snn::softmax(logits, cfg.n_actions);
    double nll = 0, mse = 0;
    std::vector<float> dl(logits.size()), dv(16);
    for (int b = 0; b < 16; ++b) {
      const int t = target[static_cast<std::size_t>(b)];
      nll -= static_cast<double>(lp[static_cast<std::size_t>(b * cfg.n_actions + t)]) / 16.0;
      for (int k = 0; k < cfg.n_actions; ++k) {
        const auto i = static_cast<std::size_t>(b * cfg.n_actions + k);
        dl[i] = (p[i] - (k == t ? 1.0F : 0.0F)) / 16.0F;
      }
      const float d = value[static_cast<std::size_t>(b)] - ret[static_cast<std::size_t>(b)];
      mse += static_cast<double>(d * d) / 16.0;
      dv[static_cast<std::size_t>(b)] = 2.0F * d / 16.0F;
    }
    if (step) {
      a.params().zero_grad();
      c.params().zero_grad();
      a.backward(dl);
      c.backward(dv);
      casrl::snn::clip_grad_norm(sets, 5.0);
      adam.step(sets);
    }
    return std::make_pair(nll, mse);
  };
  const auto first = losses(false);
  for (int it = 0; it < 150; ++it) losses(true);
  const auto last = losses(false);
  INFO("nll " << first.first << " -> " << last.first << ", mse " << first.second << " -> " << last.second);
  CHECK(last.first < 0.5 * first.first);
  CHECK(last.second < 0.2 * first.second);
}
