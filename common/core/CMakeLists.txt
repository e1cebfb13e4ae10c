casrl_library(core
  SOURCES rng.cpp error.cpp fs.cpp progress.cpp
  DEPS spdlog::spdlog fmt::fmt)
