#include "eval/metrics.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include "core/error.h"
#include "core/fs.h"

namespace casrl::eval {

double percentile_linear(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const double pos = static_cast<double>(v.size() - 1) * q / 100.0;
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return v[lo] + (v[hi] - v[lo]) * frac;
}

Table1Metrics compute_table1(const std::vector<CaseRecord>& records) {
  Table1Metrics m;
  m.cases = static_cast<int>(records.size());
  std::vector<double> etg;
  for (const CaseRecord& r : records) {
    m.collisions += r.collision ? 1 : 0;
    m.stuck += r.any_stuck ? 1 : 0;
    m.both += (r.collision && r.any_stuck) ? 1 : 0;
    m.stuck_agents += r.stuck_agents;
    m.frozen_agents += r.frozen_agents;
    if (r.all_at_goal) {
      ++m.successes;
      double sum = 0;
      for (double e : r.extra_time_to_goal_s) sum += e;
      etg.push_back(sum / static_cast<double>(r.extra_time_to_goal_s.size()));
    }
  }
  const double n = m.cases > 0 ? static_cast<double>(m.cases) : 1.0;
  m.pct_collisions = 100.0 * m.collisions / n;
  m.pct_stuck = 100.0 * m.stuck / n;
  m.pct_failures = m.pct_collisions + m.pct_stuck;
  m.etg_p50 = percentile_linear(etg, 50);
  m.etg_p75 = percentile_linear(etg, 75);
  m.etg_p90 = percentile_linear(etg, 90);
  return m;
}

void write_records_csv(const std::filesystem::path& path, const std::vector<CaseRecord>& records) {
  std::string out = "case,steps,collision,all_at_goal,any_stuck,outcome,stuck_agents,frozen_agents";
  const std::size_t n = records.empty() ? 0 : records.front().time_to_goal_s.size();
  for (std::size_t i = 0; i < n; ++i) out += fmt::format(",time_to_goal_{}", i);
  for (std::size_t i = 0; i < n; ++i) out += fmt::format(",extra_time_to_goal_{}", i);
  out += '\n';
  for (const CaseRecord& r : records) {
    out += fmt::format("{},{},{},{},{},{},{},{}", r.case_index, r.steps, r.collision ? 1 : 0, r.all_at_goal ? 1 : 0,
                       r.any_stuck ? 1 : 0, r.outcome(), r.stuck_agents, r.frozen_agents);
    for (double t : r.time_to_goal_s) out += fmt::format(",{}", t);  // shortest round-trip repr
    for (double t : r.extra_time_to_goal_s) out += fmt::format(",{}", t);
    out += '\n';
  }
  write_file_atomic(path, out);
}

namespace {

std::vector<std::string_view> split_csv(std::string_view line) {
  std::vector<std::string_view> f;
  std::size_t pos = 0;
  while (true) {
    const std::size_t c = line.find(',', pos);
    f.push_back(line.substr(pos, c == std::string_view::npos ? std::string_view::npos : c - pos));
    if (c == std::string_view::npos) break;
    pos = c + 1;
  }
  return f;
}

}  // namespace

std::vector<CaseRecord> read_records_csv(const std::filesystem::path& path) {
  const std::string text = read_file(path);
  std::istringstream in(text);
  std::string line;
  int line_no = 1;
  if (!std::getline(in, line)) throw InputError(path.string() + ":1: empty file");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const auto header = split_csv(line);
  std::map<std::string, std::size_t, std::less<>> col;
  for (std::size_t i = 0; i < header.size(); ++i) col.emplace(std::string(header[i]), i);
  for (const char* need : {"case", "steps", "collision", "all_at_goal", "any_stuck"}) {
    if (col.find(need) == col.end()) {
      throw InputError(fmt::format("{}:1: missing column '{}'", path.string(), need));
    }
  }
  std::size_t n_agents = 0;
  while (col.count(fmt::format("time_to_goal_{}", n_agents)) != 0) ++n_agents;
  if (n_agents == 0) throw InputError(path.string() + ":1: no time_to_goal_0 column");
  std::vector<CaseRecord> out;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const auto f = split_csv(line);
    if (f.size() != header.size()) {
      throw InputError(fmt::format("{}:{}: expected {} columns, found {}", path.string(), line_no, header.size(),
                                   f.size()));
    }
    auto num = [&](const std::string& name) {
      const std::string_view s = f[col.at(name)];
      double v = 0;
      const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (ec != std::errc() || p != s.data() + s.size()) {
        throw InputError(fmt::format("{}:{}: column '{}' is not a number: '{}'", path.string(), line_no, name, s));
      }
      return v;
    };
    CaseRecord r;
    r.case_index = static_cast<int>(num("case"));
    r.steps = static_cast<int>(num("steps"));
    r.collision = num("collision") != 0;
    r.all_at_goal = num("all_at_goal") != 0;
    r.any_stuck = num("any_stuck") != 0;
    if (col.count("stuck_agents") != 0) r.stuck_agents = static_cast<int>(num("stuck_agents"));
    if (col.count("frozen_agents") != 0) r.frozen_agents = static_cast<int>(num("frozen_agents"));
    for (std::size_t i = 0; i < n_agents; ++i) {
      r.time_to_goal_s.push_back(num(fmt::format("time_to_goal_{}", i)));
      r.extra_time_to_goal_s.push_back(num(fmt::format("extra_time_to_goal_{}", i)));
    }
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace casrl::eval
