casrl_library(core
  SOURCES rng.cpp error.cpp fs.cpp progress.cpp signals.cpp subprocess.cpp worker_pool.cpp memory.cpp
          teardown_deadline.cpp isa_variant.cpp
  DEPS spdlog::spdlog fmt::fmt Threads::Threads)
# The instruction set of this tree, for core/isa_variant.h.
target_compile_definitions(casrl_core PRIVATE CASRL_BUILD_ISA="${CASRL_ISA}")
