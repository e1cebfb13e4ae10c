casrl_library(eval
  SOURCES harness.cpp metrics.cpp paper.cpp svg.cpp
  DEPS casrl::sim casrl::core Threads::Threads)
