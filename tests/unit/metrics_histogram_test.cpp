// metrics::Histogram: observations land in Prometheus's `le` buckets (a value equal to a bound belongs to it),
// non-finite values are ignored, and the wire counts are what the exposition reads back.
#include <casrl.h>
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "metrics/histograms.h"

namespace metrics = casrl::metrics;

TEST_CASE("observations land in the first bucket whose bound is at least the value", "[metrics]") {
  metrics::Histogram h(metrics::kLearnerPolicyLag);  // bounds 0, 1, 2, ..., 8, 12, 16, 32, 64
  const auto& b = metrics::kLearnerPolicyLag.bounds;
  REQUIRE(h.counts().size() == b.size() + 1);
  for (double lag : {0.0, 0.0, 1.0, 3.0, 4.0, 9.0, 12.0, 13.0, 64.0, 65.0, 1e9}) h.observe(lag);
  CHECK(h.counts()[h.bucket_of(0)] == 2);
  CHECK(h.bucket_of(0) == 0);
  CHECK(h.bucket_of(12) == h.bucket_of(9));   // 9 and 12 share le="12"
  CHECK(h.bucket_of(13) == h.bucket_of(16));  // 13 is above 12
  CHECK(b[h.bucket_of(13)] == 16);
  CHECK(h.bucket_of(64) == b.size() - 1);     // le="64", the last finite bound
  CHECK(h.bucket_of(65) == b.size());         // +Inf
  CHECK(h.counts()[b.size()] == 2);           // 65 and 1e9
  CHECK(h.count() == 11);
  CHECK(h.sum() == Approx(0 + 0 + 1 + 3 + 4 + 9 + 12 + 13 + 64 + 65 + 1e9));
}

TEST_CASE("non-finite observations are ignored, so the sum stays exposable", "[metrics]") {
  metrics::Histogram h(metrics::kLearnerUpdateDuration);
  h.observe(std::numeric_limits<double>::quiet_NaN());
  h.observe(std::numeric_limits<double>::infinity());
  h.observe(-std::numeric_limits<double>::infinity());
  CHECK(h.count() == 0);
  h.observe(0.03);
  h.observe(0.01);  // on the first bound: le="0.01"
  h.observe(2e3);   // above the last bound (1000 s)
  CHECK(h.count() == 3);
  CHECK(h.counts()[0] == 1);
  CHECK(h.counts()[h.bucket_of(0.03)] == 1);
  CHECK(metrics::kLearnerUpdateDuration.bounds[h.bucket_of(0.03)] == 0.05);
  CHECK(h.counts().back() == 1);
  CHECK(std::isfinite(h.sum()));
}

TEST_CASE("the wire counts carry every bucket and the sum", "[metrics]") {
  metrics::Histogram h(metrics::kServerBatchRequests);
  for (int n : {1, 1, 3, 256, 300}) h.observe(n);
  const casrl::wire::HistogramCounts w = h.to_wire();
  REQUIRE(w.counts().size() == metrics::kServerBatchRequests.bounds.size() + 1);
  CHECK(w.counts()[0] == 2);                                          // le="1"
  CHECK(w.counts()[2] == 1);                                          // le="4"
  CHECK(w.counts()[metrics::kServerBatchRequests.bounds.size() - 3] == 1);  // le="256"
  CHECK(w.counts()[metrics::kServerBatchRequests.bounds.size() - 2] == 1);  // le="512"
  CHECK(w.sum() == 561);
}

TEST_CASE("every histogram has strictly increasing bounds and a name ending in its unit", "[metrics]") {
  for (const metrics::HistogramDef* d : {&metrics::kLearnerUpdateDuration, &metrics::kLearnerPolicyLag,
                                         &metrics::kServerRequestDuration, &metrics::kServerBatchRequests}) {
    INFO(d->name);
    REQUIRE(!d->bounds.empty());
    for (std::size_t i = 1; i < d->bounds.size(); ++i) CHECK(d->bounds[i] > d->bounds[i - 1]);
    const std::string name = d->name;
    const bool unit = name.ends_with("_seconds") || name.ends_with("_versions") || name.ends_with("_requests");
    CHECK(unit);
    CHECK(name.rfind("casrl_", 0) == 0);
  }
}
