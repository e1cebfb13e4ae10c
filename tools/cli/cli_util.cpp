// Helpers shared by the CLI commands.
#include "commands.h"

#include <fmt/format.h>

#include <unistd.h>

#include <cstdlib>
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

namespace casrl::cli {

std::string find_sibling_exe(const std::string& name) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::filesystem::path dir = self.parent_path();
  const std::filesystem::path folder = name == "casrl-learner"         ? "learner"
                                       : name == "casrl-policy-server" ? "policy_server"
                                                                       : "rollout_worker";
  std::vector<std::filesystem::path> candidates = {dir / name, dir / ".." / ".." / folder / name};
  for (const auto& c : candidates) {
    if (std::filesystem::exists(c)) return std::filesystem::weakly_canonical(c).string();
  }
  // Installed elsewhere (e.g. only casrl copied into a container): the PATH.
  if (const char* path = std::getenv("PATH"); path != nullptr) {
    std::stringstream ss(path);
    for (std::string d; std::getline(ss, d, ':');) {
      if (d.empty()) continue;
      const std::filesystem::path c = std::filesystem::path(d) / name;
      if (::access(c.c_str(), X_OK) == 0) return std::filesystem::weakly_canonical(c).string();
    }
  }
  std::string where;
  for (const auto& c : candidates) where += " " + c.string();
  throw Error(name + " not found (looked in" + where + " and $PATH); build it with ./casrl build");
}

std::string find_system_exe(const std::string& name) {
  std::string dirs = "/usr/sbin:/sbin:/usr/bin:/bin";
  if (const char* path = std::getenv("PATH"); path != nullptr) dirs = std::string(path) + ":" + dirs;
  std::stringstream ss(dirs);
  for (std::string d; std::getline(ss, d, ':');) {
    if (d.empty()) continue;
    const std::filesystem::path c = std::filesystem::path(d) / name;
    if (::access(c.c_str(), X_OK) == 0) return c.string();
  }
  return {};
}

}  // namespace casrl::cli
