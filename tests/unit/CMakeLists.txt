casrl_add_test(core_rng_test SOURCES core_rng_test.cpp LIBS casrl::core)
casrl_add_test(core_fs_test SOURCES core_fs_test.cpp LIBS casrl::core)
casrl_add_test(orca_solver_test SOURCES orca_solver_test.cpp LIBS casrl::orca)
casrl_add_test(sim_trace_test SOURCES sim_trace_test.cpp LIBS casrl::sim)
