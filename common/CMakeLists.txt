# One small library per component; dependencies are explicit (core <- sim <- eval, core <- orca, core <- snn).
add_subdirectory(core)
add_subdirectory(orca)
add_subdirectory(sim)
add_subdirectory(eval)
add_subdirectory(snn)
add_subdirectory(config)
add_subdirectory(rl)
add_subdirectory(transport)
