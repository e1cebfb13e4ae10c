#include "eval/paper.h"

#include <map>
#include <utility>

namespace casrl::eval {

namespace {

using Rows = std::map<int, PaperRow>;

// Paper Table I as printed (values mostly truncated to 2 decimals; spec 2.4).
const std::map<std::string, Rows>& table() {
  static const std::map<std::string, Rows> t = {
      {"ORCA",
       {{2, {4.4, 4.4, 0.0, 0.53, 1.05, 3.04}},
        {3, {11.0, 8.6, 2.4, 0.96, 1.51, 2.33}},
        {4, {12.4, 9.2, 3.2, 1.46, 2.42, 4.34}},
        {6, {21.2, 16.8, 4.4, 2.24, 3.91, 10.78}},
        {8, {27.0, 19.2, 7.8, 2.80, 4.34, 6.94}},
        {10, {33.2, 23.4, 9.8, 2.74, 4.08, 5.87}}}},
      {"SA-CADRL",
       {{2, {0.6, 0.6, 0.0, 0.38, 0.59, 1.10}},
        {3, {1.2, 1.0, 0.2, 0.44, 0.72, 1.18}},
        {4, {3.4, 0.6, 2.8, 0.73, 1.16, 1.68}},
        {6, {10.2, 3.0, 7.2, 1.07, 1.48, 2.01}},
        {8, {21.8, 8.6, 13.2, 1.29, 1.73, 2.25}},
        {10, {26.8, 12.4, 14.4, 1.46, 1.87, 2.31}}}},
      {"GA3C-CADRL",
       {{2, {0.6, 0.6, 0.0, 0.47, 0.83, 1.80}},
        {3, {0.2, 0.2, 0.0, 0.67, 1.23, 1.92}},
        {4, {1.2, 0.8, 0.4, 0.95, 1.44, 2.09}},
        {6, {7.8, 7.2, 0.6, 1.45, 2.06, 2.73}},
        {8, {8.8, 4.6, 4.2, 1.60, 2.08, 2.62}},
        {10, {10.0, 5.8, 4.2, 1.83, 2.33, 2.83}}}},
      {"SDDPG",
       {{2, {25.6, 25.6, 0.0, 1.53, 2.15, 2.80}},
        {3, {43.4, 40.4, 3.0, 1.76, 2.54, 3.13}},
        {4, {55.8, 51.2, 4.6, 2.14, 2.78, 3.56}},
        {6, {74.4, 69.6, 4.8, 2.64, 3.18, 3.95}},
        {8, {92.0, 81.8, 10.2, 2.84, 3.38, 4.80}},
        {10, {93.2, 86.4, 6.8, 3.26, 3.80, 4.07}}}},
      {"CASRL",
       {{2, {0.4, 0.0, 0.4, 0.52, 1.08, 1.90}},
        {3, {0.8, 0.0, 0.8, 0.50, 0.83, 1.29}},
        {4, {4.6, 0.0, 4.6, 0.68, 0.95, 1.32}},
        {6, {6.2, 0.4, 5.8, 0.94, 1.35, 1.78}},
        {8, {12.8, 2.4, 10.4, 1.11, 1.43, 1.83}},
        {10, {14.0, 3.8, 10.2, 1.11, 1.45, 1.76}}}},
  };
  return t;
}

}  // namespace

std::optional<PaperRow> paper_table1(const std::string& method, int n) {
  const auto it = table().find(method);
  if (it == table().end()) return std::nullopt;
  const auto jt = it->second.find(n);
  if (jt == it->second.end()) return std::nullopt;
  return jt->second;
}

std::optional<std::string> paper_method_for_policy(const std::string& policy) {
  if (policy == "orca") return "ORCA";
  if (policy.rfind("ckpt:", 0) == 0) return "CASRL";
  return std::nullopt;
}

}  // namespace casrl::eval
