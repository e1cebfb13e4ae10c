#pragma once
// The CASRL paper's Table I rows (printed values), to print beside casrl's own numbers.
#include <optional>
#include <string>

namespace casrl::eval {

struct PaperRow {
  double pct_failures, pct_collisions, pct_stuck;
  double etg_p50, etg_p75, etg_p90;
};

// `method` is a Table I name: "ORCA", "SA-CADRL", "GA3C-CADRL", "SDDPG", "CASRL".
std::optional<PaperRow> paper_table1(const std::string& method, int n_agents);

// Which Table I row a casrl policy is compared with ("orca" -> "ORCA", learned checkpoints -> "CASRL").
std::optional<std::string> paper_method_for_policy(const std::string& policy);

}  // namespace casrl::eval
