// Helpers shared by the CLI commands.
#include "commands.h"

#include <fmt/format.h>

#include <sstream>

#include "core/error.h"

namespace casrl::cli {

std::vector<int> parse_int_list(const std::string& s, const char* what) {
  std::vector<int> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    std::size_t used = 0;
    int v = 0;
    try {
      v = std::stoi(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || v < 0) throw UsageError(fmt::format("{}: '{}' is not a non-negative integer", what, item));
    out.push_back(v);
  }
  if (out.empty()) throw UsageError(fmt::format("{}: empty list", what));
  return out;
}

}  // namespace casrl::cli
