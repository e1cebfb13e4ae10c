casrl_library(orca SOURCES orca.cpp DEPS casrl::core)
