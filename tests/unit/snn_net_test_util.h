#pragma once
// Helpers for the tests of the ablation actors and the LSTM critic: single samples, loss weights, finite differences.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/rng.h"
#include "snn/batch.h"
#include "snn/params.h"
#include "snn_test_util.h"

namespace snn_net_test {

inline std::size_t uz(int v) { return static_cast<std::size_t>(v); }

// One sample of a batch as a batch of one.
template <class S>
casrl::snn::Batch<S> single(const casrl::snn::Batch<S>& b, int s) {
  return snn_test::slice(b, s, 1);
}

inline std::vector<double> random_weights(casrl::SplitMix64& rng, std::size_t n) {
  std::vector<double> w(n);
  for (auto& v : w) v = rng.uniform(-1.0, 1.0);
  return w;
}

inline double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}

// |a - b| relative to the larger magnitude, with a floor so that exact zeros compare absolutely.
inline double rel_err(double a, double b, double floor = 1e-4) {
  return std::abs(a - b) / std::max({std::abs(a), std::abs(b), floor});
}

// Finite differences of L = sum w * net.forward(batch) for every parameter entry and every valid input entry
// of a smooth network (double). Net provides forward(batch, out), params() and backward_inputs(w, &dh, &dother).
// Checks relative error < tol; returns the number of entries checked.
template <class Net>
int check_finite_differences(Net& net, casrl::snn::Batch<double> batch, const std::vector<double>& w, double tol) {
  auto loss = [&](const casrl::snn::Batch<double>& b) {
    std::vector<double> y;
    net.forward(b, y);
    return dot(w, y);
  };
  std::vector<double> y, dh, dob;
  net.forward(batch, y);
  net.params().zero_grad();
  net.backward_inputs(w, &dh, &dob);
  // Five-point stencil: truncation O(h^4), so h can stay large against rounding.
  const double h = 1e-4;
  auto derivative = [&](double& x) {
    const double orig = x;
    double f[4];
    const double steps[4] = {-2 * h, -h, h, 2 * h};
    for (int i = 0; i < 4; ++i) {
      x = orig + steps[i];
      f[i] = loss(batch);
    }
    x = orig;
    return (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h);
  };
  int checked = 0;
  double worst = 0;
  for (auto& p : net.params().all()) {
    for (std::size_t k = 0; k < p.size(); ++k) {
      const double fd = derivative(p.value[k]);
      const double e = rel_err(p.grad[k], fd);
      worst = std::max(worst, e);
      if (e >= tol) {
        INFO(p.name << "[" << k << "] analytic " << p.grad[k] << " fd " << fd);
        CHECK(e < tol);
      }
      ++checked;
    }
  }
  for (std::size_t k = 0; k < batch.host.size(); ++k) {
    const double e = rel_err(dh[k], derivative(batch.host[k]));
    worst = std::max(worst, e);
    INFO("host[" << k << "]");
    CHECK(e < tol);
    ++checked;
  }
  REQUIRE(dob.size() == batch.other.size());
  for (std::size_t k = 0; k < batch.other.size(); ++k) {
    const double e = rel_err(dob[k], derivative(batch.other[k]));
    worst = std::max(worst, e);
    INFO("other[" << k << "]");
    CHECK(e < tol);
    ++checked;
  }
  WARN("finite differences: " << checked << " entries, worst relative error " << worst);
  return checked;
}

}  // namespace snn_net_test
