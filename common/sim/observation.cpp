#include "sim/observation.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/error.h"
#include "sim/geometry.h"

namespace casrl::sim {

namespace {

struct Candidate {
  double key_d;  // rint(100 d) / 100 (NumPy round, ties to even)
  double p_orth;
  double row[kOtherFields];
};

// Normalisation statistics as float32 (spec 1.7).
constexpr std::array<float, kHostFields> kHostMean = {0.0f, 0.0f, 1.0f, 0.5f};
constexpr std::array<float, kHostFields> kHostStd = {5.0f, 3.14f, 1.0f, 1.0f};
constexpr std::array<float, kOtherFields> kOtherMean = {0.0f, 0.0f, 0.0f, 0.0f, 0.5f, 0.0f, 1.0f};
constexpr std::array<float, kOtherFields> kOtherStd = {5.0f, 5.0f, 1.0f, 1.0f, 1.0f, 5.0f, 1.0f};

float norm_value(double x, float mean, float std, NormPrecision p) {
  if (p == NormPrecision::kTrain) {
    const float xf = static_cast<float>(x);
    return (xf - mean) / std;
  }
  return static_cast<float>((x - static_cast<double>(mean)) / static_cast<double>(std));
}

}  // namespace

void observe(const World& world, int h, int max_others, RawObservation& out) {
  const Agent& host = world.agent(h);
  out.is_learning = host.learning ? 1.0 : 0.0;
  out.host[0] = host.dist_to_goal_m;
  out.host[1] = host.heading_ego_rad;
  out.host[2] = host.pref_speed_mps;
  out.host[3] = host.radius_m;

  const int n = world.num_agents();
  // Small fixed buffer: scenarios have at most a few dozen agents.
  thread_local std::vector<Candidate> cands;
  cands.clear();
  const double ox = host.ref_orth_x();
  const double oy = host.ref_orth_y();
  for (int j = 0; j < n; ++j) {
    if (j == h) continue;
    const Agent& o = world.agent(j);
    const double rx = o.px - host.px;
    const double ry = o.py - host.py;
    Candidate c{};
    c.row[0] = rx * host.ref_prll_x + ry * host.ref_prll_y;
    c.row[1] = rx * ox + ry * oy;
    c.row[2] = o.vx * host.ref_prll_x + o.vy * host.ref_prll_y;
    c.row[3] = o.vx * ox + o.vy * oy;
    c.row[4] = o.radius_m;
    c.row[5] = host.radius_m + o.radius_m;
    const double dist = norm2d(rx, ry);
    c.row[6] = dist - host.radius_m - o.radius_m;
    c.key_d = std::nearbyint(100.0 * (dist - host.radius_m - o.radius_m)) / 100.0;
    c.p_orth = c.row[1];
    cands.push_back(c);
  }
  std::stable_sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) {
    if (a.key_d != b.key_d) return a.key_d < b.key_d;
    return a.p_orth < b.p_orth;
  });
  const int k = std::min<int>(max_others, static_cast<int>(cands.size()));
  out.num_others = k;
  out.others.resize(static_cast<std::size_t>(k) * kOtherFields);
  for (int r = 0; r < k; ++r) {
    const double* src = cands[static_cast<std::size_t>(r)].row;
    std::copy(src, src + kOtherFields, out.others.begin() + static_cast<std::ptrdiff_t>(r) * kOtherFields);
  }
}

void normalize(const RawObservation& raw, NormPrecision p, std::span<float> host, std::span<float> others) {
  const std::size_t rows = static_cast<std::size_t>(raw.num_others) * kOtherFields;
  if (host.size() != kHostFields || others.size() != rows || raw.others.size() < rows) {
    throw Error("normalize: " + std::to_string(others.size()) + " values for " + std::to_string(raw.num_others) +
                " observed agents");
  }
  for (int i = 0; i < kHostFields; ++i) {
    host[static_cast<std::size_t>(i)] = norm_value(raw.host[i], kHostMean[static_cast<std::size_t>(i)],
                                                   kHostStd[static_cast<std::size_t>(i)], p);
  }
  for (std::size_t i = 0; i < rows; ++i) {
    const std::size_t f = i % kOtherFields;
    others[i] = norm_value(raw.others[i], kOtherMean[f], kOtherStd[f], p);
  }
}

void normalize(const RawObservation& raw, NormPrecision p, NetInput& out) {
  out.n = raw.num_others;
  out.others.resize(static_cast<std::size_t>(out.n) * kOtherFields);
  normalize(raw, p, std::span<float>(out.host, kHostFields), std::span<float>(out.others));
}

}  // namespace casrl::sim
