// The batched fast path: the spike-product kernels and FastActor decisions for many agents at once.
#include <catch2/catch.hpp>

#include <cmath>

#include "core/rng.h"
#include "snn/actor.h"
#include "snn/fast_actor.h"
#include "snn/ppo.h"
#include "snn/spike_product.h"
#include "snn_test_util.h"
#include "../support/tiny_nets.h"

using casrl::SplitMix64;
using casrl::snn::ProductInit;
using casrl::snn::ProductKernel;
using casrl::snn::SpikeProductScratch;
using casrl::snn::SpikeWeights;
using Mode = casrl::snn::FastActor::Mode;

namespace {

std::size_t sz(int a) { return static_cast<std::size_t>(a); }

std::vector<float> random_matrix(SplitMix64& rng, int rows, int cols, double density, bool binary) {
  std::vector<float> x(sz(rows) * sz(cols), 0.0F);
  for (auto& v : x) {
    if (rng.uniform(0.0, 1.0) < density) v = binary ? 1.0F : static_cast<float>(rng.uniform_int(1, 9));
  }
  return x;
}

// The reference: every output summed in ascending input order, one rounding per term.
std::vector<float> reference(const std::vector<float>& w, const std::vector<float>& b, int in, int out,
                             const std::vector<float>& x, int R, ProductInit init, const std::vector<float>& y0) {
  std::vector<float> y = y0;
  for (int r = 0; r < R; ++r) {
    for (int o = 0; o < out; ++o) {
      float acc = init == ProductInit::kZero ? 0.0F : init == ProductInit::kBias ? b[sz(o)] : y0[sz(r) * sz(out) + sz(o)];
      for (int k = 0; k < in; ++k) acc = std::fma(x[sz(r) * sz(in) + sz(k)], w[sz(o) * sz(in) + sz(k)], acc);
      y[sz(r) * sz(out) + sz(o)] = acc;
    }
  }
  return y;
}

casrl::snn::ActorConfig small_config() { return casrl::testing::small_gated_actor(); }

using snn_test::slice;

}  // namespace

TEST_CASE("spike product: dense and sparse kernels give the same bits as ascending-order sums", "[snn][fast][kernel]") {
  SplitMix64 rng(5);
  struct Shape {
    int in, out, rows;
  };
  for (const Shape sh : {Shape{7, 11, 1}, Shape{64, 64, 9}, Shape{40, 70, 13}, Shape{130, 131, 7}, Shape{512, 16, 25}}) {
    std::vector<float> w(sz(sh.in) * sz(sh.out)), b(sz(sh.out));
    for (auto& v : w) v = static_cast<float>(rng.uniform(-1.0, 1.0));
    for (auto& v : b) v = static_cast<float>(rng.uniform(-1.0, 1.0));
    SpikeWeights sw;
    sw.assign(w.data(), sh.in, 0, sh.out, b.data());
    for (const bool binary : {true, false}) {
      for (const double density : {0.0, 0.05, 0.3, 0.7, 1.0}) {
        const auto x = random_matrix(rng, sh.rows, sh.in, density, binary);
        std::vector<float> y0(sz(sh.rows) * sz(sh.out));
        for (auto& v : y0) v = static_cast<float>(rng.uniform(-3.0, 3.0));
        for (const ProductInit init : {ProductInit::kZero, ProductInit::kBias, ProductInit::kAccumulate}) {
          const auto ref = reference(w, b, sh.in, sh.out, x, sh.rows, init, y0);
          for (const bool wide : {false, true}) {  // 256- and (where the CPU has them) 512-bit registers
            const bool used = casrl::snn::set_spike_product_avx512(wide);
            for (const ProductKernel k : {ProductKernel::kSparse, ProductKernel::kDense, ProductKernel::kAuto}) {
              SpikeProductScratch s;
              std::vector<float> y = y0;
              casrl::snn::spike_product(sw, x.data(), sh.in, nullptr, sh.rows, init, y.data(), sh.out, k, binary, s);
              CAPTURE(sh.in, sh.out, sh.rows, binary, density, static_cast<int>(init), static_cast<int>(k), used);
              REQUIRE(y == ref);
            }
          }
          casrl::snn::set_spike_product_avx512(true);
        }
      }
    }
  }
}

TEST_CASE("spike product: a row list touches only the listed rows", "[snn][fast][kernel]") {
  SplitMix64 rng(6);
  const int in = 33, out = 20, R = 8;
  std::vector<float> w(sz(in) * sz(out));
  for (auto& v : w) v = static_cast<float>(rng.uniform(-1.0, 1.0));
  SpikeWeights sw;
  sw.assign(w.data(), in, 0, out, nullptr);
  const auto x = random_matrix(rng, R, in, 0.4, true);
  const std::vector<int> rows = {6, 1, 3};
  const std::vector<float> y0(sz(R) * sz(out), -7.0F);
  const auto ref = reference(w, std::vector<float>(sz(out), 0.0F), in, out, x, R, ProductInit::kZero, y0);
  for (const ProductKernel k : {ProductKernel::kSparse, ProductKernel::kDense}) {
    SpikeProductScratch s;
    std::vector<float> y = y0;
    casrl::snn::spike_product(sw, x.data(), in, rows.data(), 3, ProductInit::kZero, y.data(), out, k, true, s);
    for (int r = 0; r < R; ++r) {
      const bool listed = r == 6 || r == 1 || r == 3;
      for (int o = 0; o < out; ++o) CHECK(y[sz(r) * sz(out) + sz(o)] == (listed ? ref[sz(r) * sz(out) + sz(o)] : -7.0F));
    }
  }
}

TEST_CASE("spike product: the automatic kernel follows the measured density", "[snn][fast][kernel]") {
  SplitMix64 rng(7);
  const int in = 256, out = 64, R = 30;
  std::vector<float> w(sz(in) * sz(out), 0.5F);
  SpikeWeights sw;
  sw.assign(w.data(), in, 0, out, nullptr);
  std::vector<float> y(sz(R) * sz(out));
  SpikeProductScratch s;
  const auto sparse = random_matrix(rng, R, in, 0.5 * casrl::snn::kDenseDensity, true);
  casrl::snn::spike_product(sw, sparse.data(), in, nullptr, R, ProductInit::kZero, y.data(), out, ProductKernel::kAuto, true, s);
  CHECK(s.sparse_calls == 1);
  CHECK(s.dense_calls == 0);
  const auto dense = random_matrix(rng, R, in, std::min(1.0, 1.5 * casrl::snn::kDenseDensity), true);
  casrl::snn::spike_product(sw, dense.data(), in, nullptr, R, ProductInit::kZero, y.data(), out, ProductKernel::kAuto, true, s);
  CHECK(s.sparse_calls == 1);
  CHECK(s.dense_calls == 1);
}

TEST_CASE("batched FastActor decisions match the training forward and single calls bit for bit", "[snn][fast]") {
  struct Case {
    const char* name;
    casrl::snn::ActorConfig cfg;
  };
  const std::vector<Case> cases = {{"small", small_config()},
                                   {"cpu", casrl::snn::actor_preset("cpu")},
                                   {"paper", casrl::snn::actor_preset("paper")}};
  for (const auto& c : cases) {
    casrl::snn::Actor<float> actor(c.cfg);
    SplitMix64 rng(31);
    actor.init(rng);
    casrl::snn::FastActor sparse(c.cfg, Mode::kSparse), dense(c.cfg, Mode::kDense), autom(c.cfg, Mode::kAuto);
    for (auto* f : {&sparse, &dense, &autom}) f->load(actor.params());
    const bool paper = std::string(c.name) == "paper";
    // Batch sizes and neighbour counts: one agent, a few, and a 10-agent step with 0..9 others each.
    struct Shape {
      int B, max_len, min_len;
    };
    const std::vector<Shape> shapes = paper ? std::vector<Shape>{{1, 1, 1}, {1, 9, 9}, {10, 9, 0}}
                                            : std::vector<Shape>{{1, 1, 1}, {3, 4, 1}, {10, 9, 0}, {33, 9, 1}};
    for (const Shape sh : shapes) {
      const auto batch = snn_test::random_batch<float>(rng, sh.B, sh.max_len, sh.min_len);
      std::vector<float> logits, ps, pd, pa;
      actor.forward(batch, logits);
      const auto pt = casrl::snn::softmax(logits, c.cfg.n_actions);
      sparse.probs(batch, ps);
      dense.probs(batch, pd);
      autom.probs(batch, pa);
      CAPTURE(c.name, sh.B, sh.max_len);
      REQUIRE(ps.size() == pt.size());
      CHECK(ps == pd);  // the kernels differ, the bits do not
      CHECK(ps == pa);
      const int K = c.cfg.n_actions;
      for (int b = 0; b < batch.B; ++b) {
        CHECK(casrl::snn::argmax(pt.data() + b * K, K) == casrl::snn::argmax(ps.data() + b * K, K));
        for (int k = 0; k < K; ++k) REQUIRE(std::abs(pt[sz(b * K + k)] - ps[sz(b * K + k)]) <= 1e-6F);
      }
      // A row decides the same alone as in the batch (whatever else shares it).
      for (int b = 0; b < batch.B; b += std::max(1, batch.B / 4)) {
        std::vector<float> one;
        autom.probs(slice(batch, b, 1), one);
        for (int k = 0; k < K; ++k) CHECK(one[sz(k)] == ps[sz(b * K + k)]);
      }
    }
  }
}

TEST_CASE("FastActor: the automatic mode runs both kernels on a many-agent step", "[snn][fast]") {
  const auto cfg = casrl::snn::actor_preset("cpu");
  casrl::snn::Actor<float> actor(cfg);
  SplitMix64 rng(32);
  actor.init(rng);
  casrl::snn::FastActor fast(cfg, Mode::kAuto), sparse(cfg, Mode::kSparse);
  fast.load(actor.params());
  sparse.load(actor.params());
  const auto batch = snn_test::random_batch<float>(rng, 10, 9, 9);
  std::vector<float> a, s;
  fast.logits(batch, a);
  sparse.logits(batch, s);
  CHECK(a == s);
  const auto [dense_calls, sparse_calls] = fast.kernel_calls();
  // The V spikes (about half active) go dense, the sparse MLP spikes do not.
  CHECK(dense_calls > 2);  // more than the two real-valued input layers
  CHECK(sparse_calls > 0);
}
