#pragma once
// Instruction-set variants of a training executable. Release builds target x86-64-v3 (AVX2) so that they run on
// any such machine; a release tree built on an AVX-512 machine also holds an x86-64-v4 copy of `casrl` and
// `casrl-learner` beside them, named "<exe>.x86-64-v4" (cmake/CasrlIsaVariant.cmake). Training in that copy is
// ~1.2x faster (docs/benchmarks.md, session 12). The v3 executable hands its training commands to the copy by
// exec, so the caller's pid, signals, stdio and exit code stay the same. Evaluation never switches: its numbers
// (Table I) do not depend on the CPU.
#include <string>

namespace casrl {

// The instruction set this binary was compiled for: "x86-64-v3", "x86-64-v4" or "native".
const char* build_isa();

// Whether this CPU (and its OS) runs x86-64-v4 code: AVX-512 F, BW, CD, DQ and VL.
bool cpu_has_x86_64_v4();

// The copy of `exe` for x86-64-v4: the same path with ".x86-64-v4" appended.
std::string isa_variant_path(const std::string& exe);

// The name a copy's process keeps (/proc/PID/comm, what ps, pgrep -x and the fleet scripts look for): the
// executable's file name without the ".x86-64-v4" suffix, so that after the exec it is still "casrl-learner".
std::string process_name_for(const std::string& exe);

// Why a process would or would not switch, from its facts (pure, for tests). `env` is $CASRL_ISA or null:
// "x86-64-v3" keeps the portable code, anything else but unset or "x86-64-v4" is refused by exec_isa_variant.
struct IsaChoice {
  bool exec = false;
  std::string reason;
};
IsaChoice choose_isa_variant(const std::string& build, bool cpu_v4, bool variant_exists, const char* env);

// Replaces this process by the x86-64-v4 copy of /proc/self/exe with the same arguments when choose_isa_variant
// says so (logging the switch at info level). Returns when it does not switch, or if exec fails (logged). In the
// copy itself it renames the process to process_name_for(its path). A
// CASRL_ISA it does not know ends the process with kExitUsage and a message. Call it first in main(), before any
// thread exists.
void exec_isa_variant(char** argv);

}  // namespace casrl
