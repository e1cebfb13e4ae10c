#include "metrics/histograms.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

namespace casrl::metrics {

namespace {
constexpr std::array<double, 16> kUpdateBounds_s = {0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1,   2.5,
                                                    5,    10,    25,   50,  100,  250, 500, 1000};
constexpr std::array<double, 13> kLagBounds = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 32, 64};
constexpr std::array<double, 15> kRequestBounds_s = {25e-6, 50e-6, 100e-6, 250e-6, 500e-6, 1e-3, 2.5e-3, 5e-3,
                                                     10e-3, 25e-3, 50e-3, 100e-3, 250e-3, 500e-3, 1.0};
constexpr std::array<double, 11> kBatchBounds = {1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024};
}  // namespace

const HistogramDef kLearnerUpdateDuration{"casrl_learner_update_duration_seconds",
                                          "Duration of the PPO updates of this learner session", kUpdateBounds_s};
const HistogramDef kLearnerPolicyLag{
    "casrl_learner_policy_lag_versions",
    "Policy lag of accepted transitions (learner version at arrival minus the version that acted)", kLagBounds};
const HistogramDef kServerRequestDuration{"casrl_policy_server_request_duration_seconds",
                                          "Server-side latency of answered requests (arrival to reply written)",
                                          kRequestBounds_s};
const HistogramDef kServerBatchRequests{"casrl_policy_server_batch_requests",
                                        "Requests answered by one forward pass of the actor", kBatchBounds};

Histogram::Histogram(const HistogramDef& def) : bounds_(def.bounds), counts_(def.bounds.size() + 1, 0) {}

std::size_t Histogram::bucket_of(double value) const {
  return static_cast<std::size_t>(std::lower_bound(bounds_.begin(), bounds_.end(), value) - bounds_.begin());
}

void Histogram::observe(double value) {
  if (!std::isfinite(value)) return;
  ++counts_[bucket_of(value)];
  sum_ += value;
}

std::uint64_t Histogram::count() const { return std::accumulate(counts_.begin(), counts_.end(), std::uint64_t{0}); }

wire::HistogramCounts Histogram::to_wire() const {
  wire::HistogramCounts w;
  w.counts(counts_);
  w.sum(sum_);
  return w;
}

}  // namespace casrl::metrics
