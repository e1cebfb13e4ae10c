casrl_library(core
  SOURCES rng.cpp error.cpp fs.cpp progress.cpp signals.cpp subprocess.cpp worker_pool.cpp memory.cpp
          teardown_deadline.cpp
  DEPS spdlog::spdlog fmt::fmt Threads::Threads)
