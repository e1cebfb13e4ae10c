#pragma once
// The casrl histograms: name, help text and bucket bounds of each, defined once here. The process that observes
// a distribution accumulates it in a metrics::Histogram and sends the counts in its DDS stats sample
// (wire::HistogramCounts); every exposition of it (the process's own --metrics endpoint, `casrl monitor
// --prometheus`) reads the bounds from the same definition.
#include <casrl.h>

#include <cstdint>
#include <span>
#include <vector>

namespace casrl::metrics {

struct HistogramDef {
  const char* name;              // Prometheus family name; the unit is its suffix
  const char* help;
  std::span<const double> bounds;  // upper bounds, strictly increasing; +Inf is implicit
};

// Learner: duration of one PPO update (epochs over the full memory). The tiny test preset takes ~10-50 ms, the
// paper's configuration seconds to minutes on a CPU: a 1-2.5-5 ladder from 10 ms to 1000 s covers both.
extern const HistogramDef kLearnerUpdateDuration;
// Learner: policy lag of each accepted transition, in policy versions (learner version at arrival minus the
// version the worker acted with). Integers bounded by --max-policy-lag (default 4, older ones are dropped): one
// bucket per lag up to 8, then coarser ones for larger configured bounds.
extern const HistogramDef kLearnerPolicyLag;
// Policy server: server-side latency of one request (arrival -> reply written). A batched forward of the SNN
// actor takes ~0.1-1 ms on this CPU, plus the batch window (default 200 us): 25 us .. 1 s on a 1-2.5-5 ladder.
extern const HistogramDef kServerRequestDuration;
// Policy server: requests answered by one forward pass, 1 .. --max-batch (default 256): powers of two.
extern const HistogramDef kServerBatchRequests;

// Observations of one histogram of `def` (not thread-safe: its owner locks). Non-finite values are ignored.
class Histogram {
 public:
  explicit Histogram(const HistogramDef& def);
  void observe(double value);
  // Index of the bucket `value` lands in: the first bound >= value (Prometheus's `le`), bounds.size() for +Inf.
  std::size_t bucket_of(double value) const;
  const std::vector<std::uint64_t>& counts() const { return counts_; }
  double sum() const { return sum_; }
  std::uint64_t count() const;
  wire::HistogramCounts to_wire() const;

 private:
  std::span<const double> bounds_;
  std::vector<std::uint64_t> counts_;  // bounds.size() + 1
  double sum_ = 0;
};

}  // namespace casrl::metrics
