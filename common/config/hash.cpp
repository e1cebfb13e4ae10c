// The configuration hash: what changes the math, hashed over a deterministic serialization.
#include "config/config.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <google/protobuf/util/message_differencer.h>

#include <cstdio>

#include "snn/params.h"

namespace casrl::config {

namespace pb = google::protobuf;

namespace {

// The configuration without the keys that do not change the math (run length, checkpoint cadence, threads,
// evaluation cadence, the preset's name).
TrainConfig method_of(const TrainConfig& cfg) {
  TrainConfig c = cfg;
  c.clear_preset();
  c.clear_updates();
  c.clear_checkpoint_every();
  c.clear_threads();
  c.clear_eval_episodes();
  c.clear_eval_every();
  return c;
}

}  // namespace

std::string method_difference(const TrainConfig& a, const TrainConfig& b) {
  std::string report;
  pb::util::MessageDifferencer d;
  d.ReportDifferencesToString(&report);
  if (d.Compare(method_of(a), method_of(b))) return {};
  // One difference per line, e.g. "modified: ppo.lr[3].value: 2e-05 -> 1e-05"; joined for a log line.
  std::string out;
  std::size_t start = 0;
  while (start < report.size()) {
    std::size_t end = report.find('\n', start);
    if (end == std::string::npos) end = report.size();
    if (end > start) out += (out.empty() ? "" : "; ") + report.substr(start, end - start);
    start = end + 1;
  }
  return out;
}

std::string preset_with_method(const TrainConfig& cfg) {
  for (const auto& name : preset_names()) {
    const TrainConfig p = preset(name);
    TrainConfig c = cfg;
    c.set_seed(p.seed());  // another seed is the same recipe
    if (method_difference(p, c).empty()) return name;
  }
  return {};
}

std::uint64_t config_hash(const TrainConfig& cfg) {
  const TrainConfig c = method_of(cfg);
  std::string bytes;
  {
    pb::io::StringOutputStream sos(&bytes);
    pb::io::CodedOutputStream cos(&sos);
    cos.SetSerializationDeterministic(true);
    c.SerializeToCodedStream(&cos);
  }
  return snn::fnv1a64(bytes.data(), bytes.size());
}

std::string hash_string(std::uint64_t hash) {
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(hash));
  return buf;
}

}  // namespace casrl::config
