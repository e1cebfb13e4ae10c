#include "metrics/exposition.h"

#include <prometheus/counter.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

#include <cmath>

namespace casrl::metrics {

struct Exposition::Impl {
  // Merge: a name built twice with the same type and help is one family; another type or help throws.
  prometheus::Registry registry{prometheus::Registry::InsertBehavior::Merge};
  std::map<std::string, prometheus::Family<prometheus::Gauge>*> gauges;
  std::map<std::string, prometheus::Family<prometheus::Counter>*> counters;
  std::map<std::string, prometheus::Family<prometheus::Histogram>*> histograms;
};

Exposition::Exposition() : impl_(std::make_unique<Impl>()) {}
Exposition::~Exposition() = default;

void Exposition::gauge(const std::string& name, const std::string& help, double value, const Labels& labels) {
  auto& fam = impl_->gauges[name];
  if (fam == nullptr) fam = &prometheus::BuildGauge().Name(name).Help(help).Register(impl_->registry);
  if (std::isfinite(value)) fam->Add(labels).Set(value);
}

void Exposition::counter(const std::string& name, const std::string& help, double value, const Labels& labels) {
  auto& fam = impl_->counters[name];
  if (fam == nullptr) fam = &prometheus::BuildCounter().Name(name).Help(help).Register(impl_->registry);
  // A fresh counter per exposition: incremented once to the value the stats sample carries.
  if (std::isfinite(value) && value >= 0) fam->Add(labels).Increment(value);
}

bool Exposition::histogram(const HistogramDef& def, const wire::HistogramCounts& counts, const Labels& labels) {
  auto& fam = impl_->histograms[def.name];
  if (fam == nullptr) fam = &prometheus::BuildHistogram().Name(def.name).Help(def.help).Register(impl_->registry);
  if (counts.counts().size() != def.bounds.size() + 1 || !std::isfinite(counts.sum())) return false;
  std::vector<double> increments(counts.counts().begin(), counts.counts().end());
  const prometheus::Histogram::BucketBoundaries bounds(def.bounds.begin(), def.bounds.end());
  fam->Add(labels, bounds).ObserveMultiple(increments, counts.sum());
  return true;
}

std::vector<prometheus::MetricFamily> Exposition::collect() const { return impl_->registry.Collect(); }

std::string Exposition::text() const { return prometheus::TextSerializer().Serialize(collect()); }

}  // namespace casrl::metrics
