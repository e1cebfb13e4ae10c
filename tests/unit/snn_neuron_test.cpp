// The neuron scans of snn/detail: their results must not depend on where the allocator put a buffer, or training
// is not reproducible (exact resume, two threads).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <algorithm>
#include <memory>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include "snn/detail/eigen_ops.h"

namespace d = casrl::snn::detail;

namespace {

struct Scan {
  std::vector<float> v, s, g;
};

// A membrane potential whose sigmoid surrogate Eigen's vector exp and the scalar std::exp round differently, or
// NaN if there is none in the range searched.
float split_rounding_potential() {
  d::AlignedBuffer<float> out(16);
  std::vector<float> v(16);
  for (int i = 0; i < 4000; ++i) {
    std::fill(v.begin(), v.end(), -2.0F + 1e-3F * static_cast<float>(i));
    d::surrogates(d::Spike::S, v.data(), out.data(), v.size());
    if (out[0] != d::surrogate(d::Spike::S, v[0])) return v[0];
  }
  return std::nanf("");
}

// T steps of n membrane potentials around the firing threshold, their spikes and downstream gradients; with
// `every` set, every potential is that value.
Scan make_scan(int T, std::size_t n, float every = std::nanf("")) {
  std::mt19937 rng(7);
  std::normal_distribution<float> nd(0.0F, 1.0F);
  Scan sc;
  sc.v.resize(static_cast<std::size_t>(T) * n);
  sc.s.resize(sc.v.size());
  sc.g.resize(sc.v.size());
  for (std::size_t i = 0; i < sc.v.size(); ++i) {
    sc.v[i] = std::isnan(every) ? nd(rng) : every;
    sc.s[i] = d::fire(d::Spike::S, sc.v[i]);
    sc.g[i] = nd(rng);
  }
  return sc;
}

std::vector<float> backward(const Scan& sc, int T, std::size_t n) {
  std::vector<float> g = sc.g;
  d::neuron_backward(d::Spike::S, 1.0F, T, n, sc.v.data(), sc.s.data(), g.data());
  return g;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

TEST_CASE("neuron_backward gives the same bits on every thread whatever its heap looks like", "[snn][neuron]") {
  constexpr int T = 3;
  constexpr std::size_t n = 1003;  // not a multiple of any vector width: a scalar tail too
  // Every potential is one at which a scalar exp would change the bits, so any element computed the scalar way
  // (an unaligned head or a tail that moves with it) shows.
  const float v0 = split_rounding_potential();
  if (std::isnan(v0)) WARN("no potential in [-2, 2) where Eigen's exp and std::exp round differently");
  const Scan sc = make_scan(T, n, std::isnan(v0) ? 0.3F : v0);
  const std::vector<float> ref = backward(sc, T, n);
  // Each thread starts its own scratch after a different amount of its own heap in use, so that the scratch lands
  // at every offset modulo the vector width.
  constexpr int kThreads = 8;
  std::vector<std::vector<float>> got(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      const std::unique_ptr<char[]> ballast(new char[16 * static_cast<std::size_t>(t) + 8]);
      got[static_cast<std::size_t>(t)] = backward(sc, T, n);
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) {
    INFO("thread " << t);
    CHECK(same_bits(got[static_cast<std::size_t>(t)], ref));
  }
  // A shorter scan after a longer one (the scratch is reused) and a longer one (it grows) agree with fresh ones.
  const Scan small = make_scan(T, 37);
  const std::vector<float> small_ref = backward(small, T, 37);
  const Scan big = make_scan(T, 5001);
  const std::vector<float> big_ref = backward(big, T, 5001);
  std::thread([&] {
    CHECK(same_bits(backward(big, T, 5001), big_ref));
    CHECK(same_bits(backward(small, T, 37), small_ref));
  }).join();
}

TEST_CASE("neuron_backward's surrogates match the scalar surrogate to a few ulp", "[snn][neuron]") {
  const Scan sc = make_scan(1, 517);
  d::AlignedBuffer<float> out(517);
  for (d::Spike k : {d::Spike::R, d::Spike::S, d::Spike::G}) {
    d::surrogates(k, sc.v.data(), out.data(), out.size());
    for (std::size_t i = 0; i < out.size(); ++i) {
      const float want = d::surrogate(k, sc.v[i]);
      CHECK(std::abs(out[i] - want) <= 1e-6F * (1.0F + std::abs(want)));
    }
  }
}

TEST_CASE("surrogates refuses an output buffer it could not fill the same way at every address", "[snn][neuron]") {
  const Scan sc = make_scan(1, 64);
  d::AlignedBuffer<float> out(65);
  CHECK_THROWS_AS(d::surrogates(d::Spike::S, sc.v.data(), out.data() + 1, 64), std::logic_error);
  CHECK_NOTHROW(d::surrogates(d::Spike::S, sc.v.data(), out.data(), 64));
}
