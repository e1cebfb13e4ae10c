#include <catch2/catch.hpp>

#include <cmath>

#include "core/rng.h"
#include "snn/critic.h"
#include "snn_test_util.h"

using casrl::SplitMix64;
using casrl::snn::Critic;
using casrl::snn::CriticConfig;

namespace {

CriticConfig small_config() {
  CriticConfig c;
  c.emb = 12;
  c.heads = 2;
  c.head_dim = 4;
  c.mlp_hidden = 10;
  c.fc1 = 9;
  c.fc2 = 7;
  c.gate_bias = 0.3;
  return c;
}

double loss(Critic<double>& c, const casrl::snn::Batch<double>& b, const std::vector<double>& w) {
  std::vector<double> v;
  c.forward(b, v);
  double s = 0;
  for (std::size_t i = 0; i < v.size(); ++i) s += w[i] * v[i];
  return s;
}

}  // namespace

TEST_CASE("snn: critic parameter count matches the paper preset", "[snn][critic]") {
  Critic<float> c(casrl::snn::critic_preset("paper"));
  // Spec §6.6: GTrMeanCritic has 5,943,820 parameters including one unused 11-entry logstd.
  CHECK(c.params().count() == 5943820 - 11);
}

TEST_CASE("snn: critic gradients match central finite differences", "[snn][critic]") {
  const auto cfg = small_config();
  Critic<double> c(cfg);
  SplitMix64 rng(31);
  c.init(rng);
  // Move LayerNorm away from identity so its gradients are generic.
  for (auto& p : c.params().all()) {
    if (p.name.find(".ln") != std::string::npos) {
      for (auto& v : p.value) v += rng.uniform(-0.2, 0.2);
    }
  }
  auto batch = snn_test::random_batch<double>(rng, 4, 5);
  std::vector<double> w = {0.7, -1.3, 0.4, 1.1};
  std::vector<double> v, dh, dob;
  c.forward(batch, v);
  c.params().zero_grad();
  c.backward(w, &dh, &dob);
  const double h = 1e-6;
  int checked = 0;
  for (auto& p : c.params().all()) {
    // A few entries of every tensor.
    for (std::size_t k = 0; k < p.size(); k += 1 + p.size() / 5) {
      const double orig = p.value[k];
      p.value[k] = orig + h;
      const double lp = loss(c, batch, w);
      p.value[k] = orig - h;
      const double lm = loss(c, batch, w);
      p.value[k] = orig;
      const double fd = (lp - lm) / (2 * h);
      INFO(p.name << "[" << k << "] analytic " << p.grad[k] << " fd " << fd);
      CHECK(p.grad[k] == Approx(fd).margin(1e-7).epsilon(1e-5));
      ++checked;
    }
  }
  CHECK(checked > 100);
  REQUIRE(dob.size() == batch.other.size());
  for (std::size_t k = 0; k < batch.other.size(); k += 3) {
    const double orig = batch.other[k];
    batch.other[k] = orig + h;
    const double lp = loss(c, batch, w);
    batch.other[k] = orig - h;
    const double lm = loss(c, batch, w);
    batch.other[k] = orig;
    const double fd = (lp - lm) / (2 * h);
    CHECK(dob[k] == Approx(fd).margin(1e-7).epsilon(1e-5));
  }
  for (std::size_t k = 0; k < batch.host.size(); ++k) {
    const double orig = batch.host[k];
    batch.host[k] = orig + h;
    const double lp = loss(c, batch, w);
    batch.host[k] = orig - h;
    const double lm = loss(c, batch, w);
    batch.host[k] = orig;
    CHECK(dh[k] == Approx((lp - lm) / (2 * h)).margin(1e-7).epsilon(1e-5));
  }
}

TEST_CASE("snn: a sample's critic value does not depend on the rest of the batch, empty samples pool to zero", "[snn][critic]") {
  const auto cfg = small_config();
  Critic<float> c(cfg);
  SplitMix64 rng(32);
  c.init(rng);
  const auto batch = snn_test::random_batch<float>(rng, 3, 4);
  std::vector<float> all, one;
  c.forward(batch, all);
  for (int b = 0; b < 3; ++b) {
    c.forward(snn_test::slice(batch, b, 1), one);
    CHECK(one[0] == Approx(all[static_cast<std::size_t>(b)]).margin(1e-6));
  }
  casrl::snn::Batch<float> empty;
  const auto slot = empty.add(0);
  std::copy(batch.host.begin(), batch.host.begin() + 4, slot.host.begin());
  c.forward(empty, one);
  CHECK(std::isfinite(one[0]));
}
