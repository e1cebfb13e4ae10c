#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"
#include "core/rng.h"
#include "snn/lstm_critic.h"
#include "snn/net.h"
#include "snn_net_test_util.h"
#include "snn_test_util.h"

using casrl::SplitMix64;
using casrl::snn::Batch;
using casrl::snn::LstmCritic;
using casrl::snn::LstmCriticConfig;
using snn_net_test::uz;

namespace {

LstmCriticConfig small_config() {
  LstmCriticConfig c;
  c.hidden = 5;
  c.fc1 = 6;
  c.fc2 = 4;
  return c;
}

// Larger LSTM weights than the default init so that the gates leave their linear range.
template <class S>
void init_wide(LstmCritic<S>& c, SplitMix64& rng) {
  c.init(rng);
  for (auto& p : c.params().all()) {
    if (p.name.find(".lstm.") != std::string::npos) {
      for (auto& v : p.value) v = static_cast<S>(rng.uniform(-0.8, 0.8));
    }
  }
}

}  // namespace

TEST_CASE("snn: LSTM critic has the reference's parameter count and names", "[snn][lstm_critic]") {
  auto c = casrl::snn::make_critic<float>("lstm", casrl::snn::critic_preset("paper"));
  CHECK(c->kind() == "lstm");
  // Spec §6.5: LSTMCritic has 370,700 parameters including BaseNet's unused 11-entry logstd, which casrl does not keep.
  CHECK(c->params().count() == 370700 - 11);
  const auto& ps = c->params();
  CHECK(ps.at("critic.enc.lstm.weight_ih").shape == std::vector<int>{1024, 7});
  CHECK(ps.at("critic.enc.lstm.weight_hh").shape == std::vector<int>{1024, 256});
  CHECK(ps.at("critic.enc.lstm.bias_ih").shape == std::vector<int>{1024});
  CHECK(ps.at("critic.enc.lstm.bias_hh").shape == std::vector<int>{1024});
  CHECK(ps.at("critic.fc1.weight").shape == std::vector<int>{256, 256});
  CHECK(ps.at("critic.fc2.weight").shape == std::vector<int>{128, 260});
  CHECK(ps.at("critic.out.weight").shape == std::vector<int>{1, 128});
  // PyTorch's LSTM init U(+-1/sqrt(hidden)) (spec §6.4).
  CHECK(ps.at("critic.enc.lstm.weight_ih").init_hi == Approx(1.0 / 16));
  CHECK(ps.at("critic.enc.lstm.weight_hh").init_lo == Approx(-1.0 / 16));
}

TEST_CASE("snn: LSTM critic gradients match finite differences", "[snn][lstm_critic]") {
  LstmCritic<double> c(small_config());
  SplitMix64 rng(5);
  init_wide(c, rng);
  auto batch = snn_test::random_batch_of<double>(rng, {4, 1, 3, 0, 2});  // n = 0 runs one step on the padding row
  const auto w = snn_net_test::random_weights(rng, 5);
  const int checked = snn_net_test::check_finite_differences(c, batch, w, 1e-6);
  CHECK(static_cast<std::size_t>(checked) > c.params().count());
}

TEST_CASE("snn: LSTM critic: a sample's value and input gradients do not depend on the batch", "[snn][lstm_critic]") {
  LstmCritic<double> c(small_config());
  SplitMix64 rng(8);
  init_wide(c, rng);
  auto batch = snn_test::random_batch_of<double>(rng, {2, 5, 1, 0, 3, 5, 4});
  const auto w = snn_net_test::random_weights(rng, 7);
  std::vector<double> v1, dh1, do1;
  c.forward(batch, v1);
  c.params().zero_grad();
  c.backward_inputs(w, &dh1, &do1);
  REQUIRE(do1.size() == batch.other.size());  // the n = 0 sample's padding row gets no gradient row
  for (int s = 0; s < 7; ++s) {
    std::vector<double> v, dh, dother;
    c.forward(snn_net_test::single(batch, s), v);
    CHECK(v[0] == Approx(v1[uz(s)]).epsilon(1e-13));
    c.params().zero_grad();
    c.backward_inputs({w[uz(s)]}, &dh, &dother);
    const std::size_t off = uz(batch.offsets[uz(s)]) * 7;
    REQUIRE(dother.size() == uz(batch.lengths[uz(s)]) * 7);
    for (std::size_t k = 0; k < dother.size(); ++k) CHECK(dother[k] == Approx(do1[off + k]).margin(1e-12));
    for (std::size_t k = 0; k < 4; ++k) CHECK(dh[k] == Approx(dh1[uz(s) * 4 + k]).margin(1e-12));
  }
}

TEST_CASE("snn: LSTM critic at n = 0 reads the reference padding row", "[snn][lstm_critic]") {
  LstmCritic<double> c(small_config());
  SplitMix64 rng(9);
  init_wide(c, rng);
  auto batch = snn_test::random_batch_of<double>(rng, {0, 1});
  // Sample 1 holds the normalised padding row of spec §1.7 as its one real agent; sample 0 has none.
  const double pad[7] = {-2, -2, 0, 0, -0.5, 0, 9};
  for (int k = 0; k < 7; ++k) batch.other[uz(k)] = pad[k];
  for (int k = 0; k < 4; ++k) batch.host[uz(4 + k)] = batch.host[uz(k)];
  std::vector<double> v;
  c.forward(batch, v);
  CHECK(std::isfinite(v[0]));
  CHECK(v[0] == Approx(v[1]).epsilon(1e-14));
}

TEST_CASE("snn: LSTM critic float and double agree", "[snn][lstm_critic]") {
  const auto cfg = small_config();
  LstmCritic<double> cd(cfg);
  LstmCritic<float> cf(cfg);
  SplitMix64 rng(12);
  init_wide(cd, rng);
  cf.params().copy_values_from(cd.params());
  const auto bd = snn_test::random_batch<double>(rng, 7, 6);
  const Batch<float> bf = snn_test::to_float(bd);
  std::vector<double> vd;
  std::vector<float> vf;
  cd.forward(bd, vd);
  cf.forward(bf, vf);
  const std::vector<double> wd = snn_net_test::random_weights(rng, 7);
  std::vector<float> wf(wd.begin(), wd.end());
  for (std::size_t b = 0; b < vd.size(); ++b) CHECK(static_cast<double>(vf[b]) == Approx(vd[b]).margin(1e-5));
  cd.params().zero_grad();
  cf.params().zero_grad();
  cd.backward(wd);
  cf.backward(wf);
  for (std::size_t i = 0; i < cd.params().size(); ++i) {
    const auto& pd = cd.params()[i];
    const auto& pf = cf.params()[i];
    for (std::size_t k = 0; k < pd.size(); ++k) {
      INFO(pd.name << "[" << k << "]");
      CHECK(static_cast<double>(pf.grad[k]) == Approx(pd.grad[k]).margin(1e-4));
    }
  }
}

TEST_CASE("snn: make_critic accepts lstm and rejects unknown kinds with the accepted list", "[snn][lstm_critic]") {
  const auto kinds = casrl::snn::critic_kinds();
  CHECK(std::find(kinds.begin(), kinds.end(), "lstm") != kinds.end());
  CHECK(std::find(kinds.begin(), kinds.end(), "gtr_mean") != kinds.end());
  const auto cfg = casrl::snn::critic_preset("cpu");
  CHECK(casrl::snn::make_critic<double>("lstm", cfg)->kind() == "lstm");
  try {
    (void)casrl::snn::make_critic<float>("lstmm", cfg);
    FAIL("no exception");
  } catch (const casrl::UsageError& e) {
    const std::string msg = e.what();
    CHECK(msg.find("lstmm") != std::string::npos);
    for (const auto& k : kinds) CHECK(msg.find(k) != std::string::npos);
  }
}

TEST_CASE("snn: LSTM critic trains through the ValueNet interface", "[snn][lstm_critic]") {
  // A value net must be able to fit a target: a few plain gradient steps on (V - R)^2 reduce the loss.
  auto c = casrl::snn::make_critic<double>("lstm", casrl::snn::critic_preset("cpu"));
  SplitMix64 rng(3);
  c->init(rng);
  const auto batch = snn_test::random_batch<double>(rng, 8, 4);
  std::vector<double> ret(8);
  for (int b = 0; b < 8; ++b) ret[uz(b)] = batch.host[uz(4 * b)] - 0.5 * batch.rows(b)[0];
  auto loss = [&](std::vector<double>* grad) {
    std::vector<double> v;
    c->forward(batch, v);
    double l = 0;
    if (grad) grad->resize(8);
    for (int b = 0; b < 8; ++b) {
      const double d = v[uz(b)] - ret[uz(b)];
      l += d * d / 8;
      if (grad) (*grad)[uz(b)] = 2 * d / 8;
    }
    return l;
  };
  const double l0 = loss(nullptr);
  for (int it = 0; it < 30; ++it) {
    std::vector<double> g;
    loss(&g);
    c->params().zero_grad();
    c->backward(g);
    for (auto& p : c->params().all()) {
      for (std::size_t k = 0; k < p.size(); ++k) p.value[k] -= 0.05 * p.grad[k];
    }
  }
  CHECK(loss(nullptr) < 0.5 * l0);
}
