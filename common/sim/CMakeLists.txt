casrl_library(sim
  SOURCES world.cpp observation.cpp policy.cpp baseline_policies.cpp orca_policy.cpp scenario.cpp testcases.cpp
  DEPS casrl::core casrl::orca)
