// Training products on binary spikes (snn/blocks/spike_linear.h): the sparse kernels against a double reference.
#include <catch2/catch.hpp>

#include <cmath>

#include "core/rng.h"
#include "snn/blocks/gate.h"
#include "snn/blocks/spike_linear.h"

namespace bl = casrl::snn::blocks;
using casrl::SplitMix64;
using casrl::snn::ParamSet;

namespace {

template <class S>
bl::Mat<S> spikes(SplitMix64& rng, int rows, int cols, double density) {
  bl::Mat<S> x(rows, cols);
  for (Eigen::Index k = 0; k < x.size(); ++k) x(k) = rng.uniform(0.0, 1.0) < density ? S(1) : S(0);
  return x;
}

bl::Mat<float> uniform(SplitMix64& rng, int rows, int cols) {
  bl::Mat<float> m(rows, cols);
  for (Eigen::Index k = 0; k < m.size(); ++k) m(k) = static_cast<float>(rng.uniform(-1.0, 1.0));
  return m;
}

ParamSet<double> as_double(const ParamSet<float>& f) {
  ParamSet<double> d;
  for (std::size_t i = 0; i < f.size(); ++i) {
    std::vector<int> shape(f[i].shape.begin(), f[i].shape.end());
    d.add(f[i].name, shape, 0.0, 0.0);
    for (std::size_t k = 0; k < f[i].size(); ++k) {
      d[i].value[k] = static_cast<double>(f[i].value[k]);
      d[i].grad[k] = static_cast<double>(f[i].grad[k]);
    }
  }
  return d;
}

double max_abs_diff(const bl::Mat<float>& a, const bl::Mat<double>& b) {
  REQUIRE(a.rows() == b.rows());
  REQUIRE(a.cols() == b.cols());
  return (a.cast<double>() - b).cwiseAbs().maxCoeff();
}

}  // namespace

TEST_CASE("spike_linear: sums of weight rows give the GEMM's products at odd widths, with and without bias",
          "[snn][spike_linear]") {
  SplitMix64 rng(11);
  for (int in : {7, 64, 100}) {
    for (int out : {16, 64, 130}) {
      for (bool bias : {true, false}) {
        ParamSet<float> ps;
        const bl::Lin l = bl::add_linear(ps, "l", out, in, bias);
        ps.init_default(rng);
        const ParamSet<double> pd = as_double(ps);
        const auto x = spikes<float>(rng, in, 37, 0.2);
        const bl::Mat<double> xd = x.cast<double>();
        bl::SpikeOperand<float> op;
        op.set(x, true, 1.0);
        REQUIRE(op.sparse);
        bl::SpikeLinearScratch s;
        bl::Mat<float> y;
        bl::spike_linear(ps, l, op, y, false, s);
        bl::Mat<double> yd(out, 37);
        casrl::snn::detail::linear(pd, l, xd, yd);
        CHECK(max_abs_diff(y, yd) < 1e-5);
        // accumulate: y += W x, no bias
        bl::spike_linear(ps, l, op, y, true, s);
        yd.noalias() += casrl::snn::detail::W(pd, l) * xd;
        CHECK(max_abs_diff(y, yd) < 1e-5);
      }
    }
  }
}

TEST_CASE("spike_linear_grad adds gy x^T over the active inputs to what the gradient already holds",
          "[snn][spike_linear]") {
  SplitMix64 rng(12);
  for (int in : {5, 64, 70}) {
    for (int out : {9, 64, 200}) {
      ParamSet<float> ps;
      const bl::Lin l = bl::add_linear(ps, "l", out, in);
      ps.init_default(rng);
      for (auto& g : ps[0].grad) g = static_cast<float>(rng.uniform(-1.0, 1.0));  // earlier contributions
      for (auto& g : ps[1].grad) g = static_cast<float>(rng.uniform(-1.0, 1.0));
      ParamSet<double> pd = as_double(ps);
      const auto x = spikes<float>(rng, in, 45, 0.3);
      const auto gy = uniform(rng, out, 45);
      bl::SpikeOperand<float> op;
      op.set(x, true, 1.0);
      bl::SpikeLinearScratch s;
      bl::spike_linear_grad(ps, l, op, gy, s);
      casrl::snn::detail::linear_grad_params(pd, l, x.cast<double>().eval(), gy.cast<double>().eval());
      for (std::size_t i = 0; i < 2; ++i) {
        double worst = 0;
        for (std::size_t k = 0; k < ps[i].size(); ++k) {
          worst = std::max(worst, std::abs(static_cast<double>(ps[i].grad[k]) - pd[i].grad[k]));
        }
        INFO("param " << ps[i].name << " in " << in << " out " << out);
        CHECK(worst < 1e-5);
      }
    }
  }
}

TEST_CASE("spike_linear: only float binary inputs below the density threshold take the sparse kernels",
          "[snn][spike_linear]") {
  SplitMix64 rng(13);
  const auto sparse_x = spikes<float>(rng, 64, 50, 0.1);
  const auto dense_x = spikes<float>(rng, 64, 50, 0.95);
  bl::SpikeOperand<float> op;
  op.set(sparse_x, true);
  CHECK(op.sparse);
  op.set(sparse_x, false);  // a real-valued input
  CHECK_FALSE(op.sparse);
  op.set(dense_x, true);
  CHECK_FALSE(op.sparse);
  const auto wide = spikes<float>(rng, 512, 20, 0.5);  // above the 512-wide threshold, below the 64-wide one
  op.set(wide, true);
  CHECK_FALSE(op.sparse);
  const auto narrow = spikes<float>(rng, 64, 200, 0.5);
  op.set(narrow, true);
  CHECK(op.sparse);
  bl::SpikeOperand<double> opd;
  const auto xd = spikes<double>(rng, 64, 50, 0.1);
  opd.set(xd, true);
  CHECK_FALSE(opd.sparse);  // double, the fixtures' reference precision, always takes the GEMM
}

TEST_CASE("spike_linear: a spiking gate on sparse spikes matches the same gate in double", "[snn][spike_linear]") {
  SplitMix64 rng(14);
  const int E = 64, n = 90;
  ParamSet<float> ps;
  bl::Gate<float> gate;
  gate.add_params(ps, "g", E, 0.0, true);  // b_g = 0: z fires, so the h and r paths run too
  ps.init_default(rng);
  ParamSet<double> pd;
  bl::Gate<double> gd;
  gd.add_params(pd, "g", E, 0.0, true);
  pd.copy_values_from(ps);
  const auto x = spikes<float>(rng, E, n, 0.25), y = spikes<float>(rng, E, n, 0.3);
  const bl::Mat<double> xd = x.cast<double>(), yd = y.cast<double>();
  gate.forward(ps, x, y);
  gd.forward(pd, xd, yd);
  REQUIRE(gate.opx.sparse);
  REQUIRE(gate.opy.sparse);
  CHECK(max_abs_diff(gate.zp, gd.zp) < 1e-5);
  CHECK(max_abs_diff(gate.hp, gd.hp) < 1e-5);
  REQUIRE(gate.o.cast<double>() == gd.o);
  REQUIRE(gate.z.sum() > 0);
  const auto go = uniform(rng, E, n);
  bl::Mat<float> gx, gy;
  bl::Mat<double> gxd, gyd;
  ps.zero_grad();
  pd.zero_grad();
  gate.backward(ps, x, y, go, gx, gy);
  gd.backward(pd, xd, yd, go.cast<double>(), gxd, gyd);
  CHECK(max_abs_diff(gx, gxd) < 1e-4);
  CHECK(max_abs_diff(gy, gyd) < 1e-4);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    double worst = 0, scale = 0;
    for (std::size_t k = 0; k < ps[i].size(); ++k) {
      worst = std::max(worst, std::abs(static_cast<double>(ps[i].grad[k]) - pd[i].grad[k]));
      scale = std::max(scale, std::abs(pd[i].grad[k]));
    }
    INFO("param " << ps[i].name);
    CHECK(scale > 0);
    CHECK(worst < 1e-4 * std::max(1.0, scale));
  }
}
