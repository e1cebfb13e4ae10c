#include <catch2/catch.hpp>

#include <cmath>

#include "core/rng.h"
#include "snn/ppo.h"

using namespace casrl::snn;

TEST_CASE("snn: Adam matches the PyTorch update on a tiny case", "[snn][ppo]") {
  ParamSet<double> ps;
  ps.add("w", {2}, 0, 0);
  ps[0].value = {1.0, -2.0};
  Adam<double> adam(0.1);
  std::vector<ParamSet<double>*> sets{&ps};
  ps[0].grad = {0.5, -1.0};
  adam.step(sets);
  // Step 1: m_hat = g, v_hat = g^2, so the update is lr * g / (|g| + eps).
  CHECK(ps[0].value[0] == Approx(1.0 - 0.1 * 0.5 / (0.5 + 1e-8)).epsilon(1e-12));
  CHECK(ps[0].value[1] == Approx(-2.0 + 0.1 * 1.0 / (1.0 + 1e-8)).epsilon(1e-12));
  ps[0].grad = {0.5, 0.0};
  adam.step(sets);
  // Step 2 by hand for element 1: m = 0.9*0.1*(-1) = -0.09, v = 0.999*0.001*1 = 0.000999.
  const double m = -0.09, v = 0.000999;
  const double upd = 0.1 / (1 - 0.81) * m / (std::sqrt(v) / std::sqrt(1 - 0.999 * 0.999) + 1e-8);
  CHECK(ps[0].value[1] == Approx(-2.0 + 0.1 / (1.0 + 1e-8) - upd).epsilon(1e-12));
}

TEST_CASE("snn: global-norm clipping over several sets skips untrainable tensors", "[snn][ppo]") {
  ParamSet<float> a, b;
  a.add("x", {1}, 0, 0);
  b.add("y", {1}, 0, 0);
  b.add("frozen", {1}, 0, 0);
  a[0].grad = {3.0F};
  b[0].grad = {4.0F};
  b[1].grad = {100.0F};
  b[1].trainable = false;
  std::vector<ParamSet<float>*> sets{&a, &b};
  CHECK(clip_grad_norm(sets, 1.0) == Approx(5.0));
  CHECK(a[0].grad[0] == Approx(0.6F).epsilon(1e-5));
  CHECK(b[0].grad[0] == Approx(0.8F).epsilon(1e-5));
  CHECK(b[1].grad[0] == 100.0F);
  // Below the limit nothing changes.
  CHECK(clip_grad_norm(sets, 10.0) == Approx(1.0).epsilon(1e-5));
  CHECK(a[0].grad[0] == Approx(0.6F).epsilon(1e-5));
}

TEST_CASE("snn: PPO objective gradients match finite differences", "[snn][ppo]") {
  casrl::SplitMix64 rng(7);
  const int B = 6, K = 5;
  std::vector<double> logits(B * K), old(B), adv(B), ret(B), val(B);
  for (auto& v : logits) v = rng.uniform(-2, 2);
  std::vector<int> acts(B);
  for (int b = 0; b < B; ++b) {
    acts[static_cast<std::size_t>(b)] = static_cast<int>(rng.uniform_int(0, K - 1));
    // Old log-probs spread so that some ratios are clipped on each side.
    old[static_cast<std::size_t>(b)] =
        log_softmax(logits, K)[static_cast<std::size_t>(b * K + acts[static_cast<std::size_t>(b)])] +
        rng.uniform(-0.6, 0.6);
    adv[static_cast<std::size_t>(b)] = rng.uniform(-1, 1);
    ret[static_cast<std::size_t>(b)] = rng.uniform(-1, 1);
    val[static_cast<std::size_t>(b)] = rng.uniform(-1, 1);
  }
  PpoCoefs c;
  c.value_coef = 3.0;
  const auto r = ppo_objective(logits, K, acts, old, adv, ret, val, c);
  int clipped = 0;
  for (double q : r.ratio) clipped += (q < 0.8 || q > 1.2) ? 1 : 0;
  CHECK(clipped > 0);
  const double h = 1e-6;
  for (std::size_t i = 0; i < logits.size(); ++i) {
    auto lp = logits, lm = logits;
    lp[i] += h;
    lm[i] -= h;
    const double fd = (ppo_objective(lp, K, acts, old, adv, ret, val, c).total -
                       ppo_objective(lm, K, acts, old, adv, ret, val, c).total) /
                      (2 * h);
    CHECK(r.grad_logits[i] == Approx(fd).margin(1e-8));
  }
  for (std::size_t b = 0; b < val.size(); ++b) {
    auto vp = val, vm = val;
    vp[b] += h;
    vm[b] -= h;
    const double fd = (ppo_objective(logits, K, acts, old, adv, ret, vp, c).total -
                       ppo_objective(logits, K, acts, old, adv, ret, vm, c).total) /
                      (2 * h);
    CHECK(r.grad_value[b] == Approx(fd).margin(1e-8));
  }
}

TEST_CASE("snn: log_softmax, entropy and categorical sampling", "[snn][ppo]") {
  const std::vector<double> z = {0.0, std::log(3.0)};  // p = 1/4, 3/4
  const auto lp = log_softmax(z, 2);
  CHECK(std::exp(lp[0]) == Approx(0.25));
  CHECK(entropy(z, 2)[0] == Approx(-(0.25 * std::log(0.25) + 0.75 * std::log(0.75))));
  const auto p = softmax(z, 2);
  casrl::SplitMix64 rng(9), rng2(9);
  int ones = 0;
  for (int i = 0; i < 20000; ++i) {
    const int a = sample_categorical(p.data(), 2, rng);
    CHECK(a == sample_categorical(p.data(), 2, rng2));  // same stream, same draws
    ones += a;
  }
  CHECK(ones / 20000.0 == Approx(0.75).margin(0.015));
  const std::vector<float> pz = {0.0F, 1.0F, 0.0F};
  for (int i = 0; i < 100; ++i) CHECK(sample_categorical(pz.data(), 3, rng) == 1);
  CHECK(argmax(p.data(), 2) == 1);
}
