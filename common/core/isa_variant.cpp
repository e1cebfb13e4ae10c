#include "core/isa_variant.h"

#include <spdlog/spdlog.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "core/error.h"

#ifndef CASRL_BUILD_ISA
#error "CASRL_BUILD_ISA must name the instruction set of this tree (set by common/core/CMakeLists.txt)"
#endif

namespace casrl {

namespace fs = std::filesystem;

namespace {
constexpr const char* kV3 = "x86-64-v3";
constexpr const char* kV4 = "x86-64-v4";
}  // namespace

const char* build_isa() { return CASRL_BUILD_ISA; }

bool cpu_has_x86_64_v4() {
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  // libgcc checks the OS's XSAVE state too (XCR0: the 512-bit registers are saved on context switches).
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl");
#else
  return false;
#endif
}

std::string isa_variant_path(const std::string& exe) { return exe + "." + kV4; }

std::string process_name_for(const std::string& exe) {
  std::string name = fs::path(exe).filename().string();
  const std::string suffix = std::string(".") + kV4;
  if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
    name.resize(name.size() - suffix.size());
  }
  return name;
}

IsaChoice choose_isa_variant(const std::string& build, bool cpu_v4, bool variant_exists, const char* env) {
  const std::string want = env != nullptr ? env : "";
  if (!want.empty() && want != kV3 && want != kV4) {
    throw UsageError("CASRL_ISA='" + want + "' is not an instruction set casrl builds; use " + kV3 + " (portable) or " +
                     kV4 + " (AVX-512), or leave it unset");
  }
  if (build != kV3) return {false, "this binary is the " + build + " build"};
  if (want == kV3) return {false, "CASRL_ISA=x86-64-v3 keeps the portable build"};
  if (!cpu_v4) return {false, "this CPU has no AVX-512 (x86-64-v4)"};
  if (!variant_exists) return {false, "no x86-64-v4 copy beside this executable"};
  return {true, "this CPU has AVX-512: running the x86-64-v4 copy"};
}

void exec_isa_variant(char** argv) {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) {
    spdlog::debug("instruction set: cannot read /proc/self/exe ({}); staying on {}", ec.message(), build_isa());
    return;
  }
  if (std::string(build_isa()) == kV4) {
    // The copy: keep the portable executable's process name (the kernel keeps 15 characters of it).
    ::prctl(PR_SET_NAME, process_name_for(self.string()).substr(0, 15).c_str(), 0, 0, 0);
  }
  const std::string variant = isa_variant_path(self.string());
  const bool exists = ::access(variant.c_str(), X_OK) == 0;
  IsaChoice c;
  try {
    c = choose_isa_variant(build_isa(), cpu_has_x86_64_v4(), exists, std::getenv("CASRL_ISA"));
  } catch (const UsageError& e) {
    spdlog::error("{}", e.what());  // before main's own error handling exists: end here, with its exit code
    std::exit(kExitUsage);
  }
  if (!c.exec) {
    spdlog::debug("instruction set {}: {}", build_isa(), c.reason);
    return;
  }
  spdlog::info("{} ({})", c.reason, variant);
  ::execv(variant.c_str(), argv);
  spdlog::warn("could not exec {} ({}); continuing with the {} build", variant, std::strerror(errno), build_isa());
}

}  // namespace casrl
