#pragma once
// Runs the casrl CLI of this build with arguments, stdout and stderr together, for the CLI's end-to-end tests.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace casrl::testing {

inline const std::string& cli_path() {
  static const std::string p = std::string(CASRL_BINARY_DIR) + "/tools/cli/casrl";
  return p;
}

struct CliResult {
  int code;  // exit status, -1 when killed by a signal
  std::string output;
};

// Any command line (a shell runs it), stdout and stderr together.
inline CliResult run_command(const std::string& command) {
  FILE* p = ::popen((command + " 2>&1").c_str(), "r");
  if (p == nullptr) throw std::runtime_error("popen failed for " + command);
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p) != nullptr) out += buf.data();
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

inline CliResult run_cli(const std::string& args) { return run_command(cli_path() + " " + args); }

}  // namespace casrl::testing
