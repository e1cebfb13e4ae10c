casrl_library(core
  SOURCES rng.cpp error.cpp fs.cpp progress.cpp signals.cpp subprocess.cpp
  DEPS spdlog::spdlog fmt::fmt)
