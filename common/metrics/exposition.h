#pragma once
// One Prometheus exposition: gauges, counters and histograms added by name into a prometheus-cpp registry, then
// rendered as text format 0.0.4 (prometheus::TextSerializer) or collected by the --metrics server. A family is
// created the first time its name is added; later additions with other labels join it. Label values are escaped
// by the library. Values that are not finite are left out (a rate before there is one has no sample).
#include <casrl.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "metrics/histograms.h"

namespace prometheus {
struct MetricFamily;
}

namespace casrl::metrics {

using Labels = std::map<std::string, std::string>;

class Exposition {
 public:
  Exposition();
  ~Exposition();
  Exposition(const Exposition&) = delete;
  Exposition& operator=(const Exposition&) = delete;

  void gauge(const std::string& name, const std::string& help, double value, const Labels& labels = {});
  void counter(const std::string& name, const std::string& help, double value, const Labels& labels = {});
  // A histogram of `def` from the counts a stats sample carried. False (and no series) when they do not fit
  // `def` (counts.size() != bounds + 1, a non-finite sum): a hostile or mismatched sample is not exposed.
  bool histogram(const HistogramDef& def, const wire::HistogramCounts& counts, const Labels& labels = {});

  std::string text() const;                              // Prometheus text format 0.0.4
  std::vector<prometheus::MetricFamily> collect() const;  // what the --metrics server serves

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace casrl::metrics
