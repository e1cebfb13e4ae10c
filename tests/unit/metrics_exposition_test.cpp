// metrics::Exposition: prometheus-cpp's registry and text serializer fed with gauges, counters and histograms
// from stats-sample counts; the text parses, histograms are cumulative with _sum and _count, and a histogram
// built from wire counts is exactly the one prometheus-cpp builds from the same observations.
#include <casrl.h>
#include <catch2/catch.hpp>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

#include <cmath>
#include <limits>

#include "../support/prometheus_text.h"
#include "metrics/exposition.h"
#include "metrics/histograms.h"

namespace metrics = casrl::metrics;
using casrl::testing::parse_prometheus;

TEST_CASE("a histogram from wire counts has cumulative buckets, sum and count, and parses", "[metrics]") {
  metrics::Histogram h(metrics::kServerRequestDuration);
  for (double s : {30e-6, 40e-6, 80e-6, 0.0012, 0.3, 5.0}) h.observe(s);
  metrics::Exposition e;
  REQUIRE(e.histogram(metrics::kServerRequestDuration, h.to_wire(), {{"server", "00000000000000ab"}}));
  const std::string text = e.text();
  INFO(text);
  const auto p = parse_prometheus(text);
  const std::string n = metrics::kServerRequestDuration.name;
  CHECK(p.type.at(n) == "histogram");
  CHECK(p.help.at(n) == metrics::kServerRequestDuration.help);
  const std::map<std::string, std::string> srv{{"server", "00000000000000ab"}};
  auto bucket = [&](const char* le) {
    auto l = srv;
    l["le"] = le;
    return p.value(n + "_bucket", l);
  };
  CHECK(bucket("2.5e-05") == 0.0);
  CHECK(bucket("5e-05") == 2.0);
  CHECK(bucket("0.0001") == 3.0);
  CHECK(bucket("0.0025") == 4.0);
  CHECK(bucket("0.5") == 5.0);
  CHECK(bucket("1") == 5.0);
  CHECK(bucket("+Inf") == 6.0);
  CHECK(p.value(n + "_count", srv) == 6.0);
  CHECK(*p.value(n + "_sum", srv) == Approx(30e-6 + 40e-6 + 80e-6 + 0.0012 + 0.3 + 5.0));
}

TEST_CASE("wire counts expose the same histogram prometheus-cpp builds from the observations", "[metrics]") {
  const std::vector<double> lags = {0, 0, 0, 1, 1, 2, 4, 7, 9, 20, 100};
  metrics::Histogram ours(metrics::kLearnerPolicyLag);
  prometheus::Registry reg;
  auto& fam = prometheus::BuildHistogram()
                  .Name(metrics::kLearnerPolicyLag.name)
                  .Help(metrics::kLearnerPolicyLag.help)
                  .Register(reg);
  auto& lib = fam.Add({}, prometheus::Histogram::BucketBoundaries(metrics::kLearnerPolicyLag.bounds.begin(),
                                                                   metrics::kLearnerPolicyLag.bounds.end()));
  for (double v : lags) {
    ours.observe(v);
    lib.Observe(v);
  }
  metrics::Exposition e;
  REQUIRE(e.histogram(metrics::kLearnerPolicyLag, ours.to_wire()));
  CHECK(e.text() == prometheus::TextSerializer().Serialize(reg.Collect()));
}

TEST_CASE("wire counts that do not fit the histogram's buckets are not exposed", "[metrics]") {
  metrics::Exposition e;
  casrl::wire::HistogramCounts bad;
  bad.counts({1, 2, 3});  // the update histogram has 16 bounds + Inf
  bad.sum(1.0);
  CHECK_FALSE(e.histogram(metrics::kLearnerUpdateDuration, bad));
  metrics::Histogram h(metrics::kLearnerUpdateDuration);
  casrl::wire::HistogramCounts nan_sum = h.to_wire();
  nan_sum.sum(std::numeric_limits<double>::quiet_NaN());
  CHECK_FALSE(e.histogram(metrics::kLearnerUpdateDuration, nan_sum));
  casrl::wire::HistogramCounts empty;  // a sample from a process that sends none
  CHECK_FALSE(e.histogram(metrics::kLearnerUpdateDuration, empty));
  const std::string text = e.text();
  CHECK(text.find("casrl_learner_update_duration_seconds") == std::string::npos);
  CHECK_NOTHROW(parse_prometheus(text));
}

TEST_CASE("gauges and counters are typed, label values escaped, non-finite values left out", "[metrics]") {
  metrics::Exposition e;
  e.gauge("casrl_test_rate", "A rate", 0.25, {{"outcome", "goal"}});
  e.gauge("casrl_test_rate", "A rate", std::numeric_limits<double>::quiet_NaN(), {{"outcome", "collision"}});
  e.counter("casrl_test_things_total", "Things", 7);
  e.gauge("casrl_test_info", "Labels", 1, {{"scenario", "family=\"circle\" a\\b\nc"}});
  const std::string text = e.text();
  INFO(text);
  const auto p = parse_prometheus(text);
  CHECK(p.type.at("casrl_test_rate") == "gauge");
  CHECK(p.type.at("casrl_test_things_total") == "counter");
  CHECK(p.value("casrl_test_rate", {{"outcome", "goal"}}) == 0.25);
  CHECK_FALSE(p.value("casrl_test_rate", {{"outcome", "collision"}}).has_value());
  CHECK(p.value("casrl_test_things_total") == 7.0);
  CHECK(p.value("casrl_test_info", {{"scenario", "family=\"circle\" a\\b\nc"}}) == 1.0);  // round-trips
  CHECK(text.find("scenario=\"family=\\\"circle\\\" a\\\\b\\nc\"") != std::string::npos);
}

TEST_CASE("the test's reader rejects what a scraper would reject", "[metrics]") {
  CHECK_THROWS(parse_prometheus("casrl_x 1\n"));                                        // no # TYPE
  CHECK_THROWS(parse_prometheus("# HELP casrl_x x\n# TYPE casrl_x gauge\ncasrl_x one\n"));  // bad value
  CHECK_THROWS(parse_prometheus("# HELP h h\n# TYPE h histogram\nh_bucket{le=\"1\"} 2\nh_bucket{le=\"+Inf\"} 1\n"
                                "h_sum 1\nh_count 1\n"));  // not cumulative
  CHECK_THROWS(parse_prometheus("# HELP h h\n# TYPE h histogram\nh_bucket{le=\"+Inf\"} 2\nh_sum 1\nh_count 1\n"));
  CHECK_NOTHROW(parse_prometheus("# HELP h h\n# TYPE h histogram\nh_bucket{le=\"+Inf\"} 1\nh_sum 1\nh_count 1\n"));
}
