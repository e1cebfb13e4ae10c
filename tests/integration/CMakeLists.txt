# Tests that run whole commands or many episodes; selected with `ctest -L integration`.
casrl_add_test(cli_eval_test SOURCES cli_eval_test.cpp LABELS integration)
add_dependencies(cli_eval_test casrl_cli)
casrl_add_test(eval_table1_test SOURCES eval_table1_test.cpp LIBS casrl::eval LABELS integration)
casrl_add_test(train_test SOURCES train_test.cpp LIBS casrl::rl LABELS integration)
casrl_add_test(train_compat_test SOURCES train_compat_test.cpp LIBS casrl::rl LABELS integration)
casrl_add_test(cli_train_test SOURCES cli_train_test.cpp LIBS casrl::core casrl::config LABELS integration)
add_dependencies(cli_train_test casrl_cli casrl_learner)
# With the x86-64-v4 copies (cmake/CasrlIsaVariant.cmake) the test requires them and runs them.
target_compile_definitions(cli_train_test PRIVATE CASRL_EXPECT_ISA_V4=$<BOOL:${CASRL_ISA_V4_COPIES}>)
if(CASRL_ISA_V4_COPIES)
  add_dependencies(cli_train_test casrl_isa_v4)
endif()
casrl_add_test(train_selection_test SOURCES train_selection_test.cpp LABELS integration)
add_dependencies(train_selection_test casrl_cli)
# `casrl bench`: train (two binaries) and dds (its peer processes over DDS, domain CASRL_TEST_DOMAIN_BASE + 41).
casrl_add_test(cli_bench_test SOURCES cli_bench_test.cpp LIBS casrl::transport casrl::core LABELS integration LOCK casrl_fleet)
add_dependencies(cli_bench_test casrl_cli)
casrl_add_test(model_regression_test SOURCES model_regression_test.cpp LIBS casrl::rl casrl::eval LABELS integration)
# Learner + worker processes over DDS on this machine (fault injection, restarts, scenario commands).
casrl_add_test(fleet_test SOURCES fleet_test.cpp LIBS casrl::transport casrl::config casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(fleet_test casrl_cli casrl_learner casrl_worker)
# A learner SIGKILLed at 50 moments, most inside a (slowed) checkpoint write; resumes every time.
casrl_add_test(checkpoint_kill_test SOURCES checkpoint_kill_test.cpp LIBS casrl::transport casrl::config casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(checkpoint_kill_test casrl_learner casrl_worker)
# The fleet across three simulated hosts (network namespaces, Discovery Server, multicast blocked); needs root
# (CAP_SYS_ADMIN + CAP_NET_ADMIN), else it skips (exit 77). See docs/deploy.md.
add_test(NAME netns_fleet
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/netns_fleet_test.sh $<TARGET_FILE:casrl_learner> $<TARGET_FILE:casrl_worker>
          $<TARGET_FILE:casrl_cli>)
set_tests_properties(netns_fleet PROPERTIES LABELS integration SKIP_RETURN_CODE 77 TIMEOUT 180 RESOURCE_LOCK casrl_fleet)
# Chaos soak (short): a fleet trained under seeded worker SIGKILLs, SIGSTOP/SIGCONTs and learner SIGKILLs; `casrl
# chaos` checks the invariants and exits 1 when one fails. DDS domain CASRL_TEST_DOMAIN_BASE + 20.
add_test(NAME chaos_soak
  COMMAND bash -c "exec \"$0\" chaos --minutes 1.5 --workers 3 --seed 1 --fault-every 5 --domain $(( \${CASRL_TEST_DOMAIN_BASE:-40} + 20 ))"
          $<TARGET_FILE:casrl_cli>)
set_tests_properties(chaos_soak PROPERTIES LABELS integration TIMEOUT 400 RESOURCE_LOCK casrl_fleet)
# Chaos soak over network-namespace hosts (learner + discovery server on one, a worker on each other): the same
# faults plus worker link cuts of 0.5-5.5 s; a cut past --worker-timeout must close the session and the worker must
# re-register. Skips (77) where the machine forbids network namespaces. DDS domain CASRL_TEST_DOMAIN_BASE + 19.
add_test(NAME chaos_netns_soak
  COMMAND bash -c "exec \"$0\" chaos --netns --minutes 1.5 --workers 2 --seed 3 --fault-every 5 --domain $(( \${CASRL_TEST_DOMAIN_BASE:-40} + 19 ))"
          $<TARGET_FILE:casrl_cli>)
set_tests_properties(chaos_netns_soak PROPERTIES LABELS integration SKIP_RETURN_CODE 77 TIMEOUT 400 RESOURCE_LOCK casrl_fleet)
# The policy server process over DDS (answers, bad requests, checkpoint reload, --follow during a fleet).
casrl_add_test(policy_server_test SOURCES policy_server_test.cpp
  LIBS casrl_policy_core casrl::transport casrl::rl casrl::config casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(policy_server_test casrl_learner casrl_worker casrl_policy_server)
# cmake --install + an outside project built against casrl::policy, compared with the policy server.
casrl_add_test(install_test SOURCES install_test.cpp
  LIBS casrl_policy_core casrl::transport casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(install_test casrl_policy casrl_policy_server)
# The DDS request/reply pattern: resending idempotent requests.
casrl_add_test(transport_rpc_test SOURCES transport_rpc_test.cpp LIBS casrl::transport casrl::core
  LABELS integration
  LOCK casrl_fleet)
# Checkpoint catalogue + `casrl ckpt pull` from a running fleet.
casrl_add_test(checkpoint_pull_test SOURCES checkpoint_pull_test.cpp LIBS casrl::transport casrl::rl casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(checkpoint_pull_test casrl_cli casrl_learner casrl_worker)
# casrl robots: world + robot processes + policy server over DDS, compared with the in-process run.
casrl_add_test(robots_test SOURCES robots_test.cpp LIBS casrl::eval casrl::rl casrl::transport casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(robots_test casrl_cli casrl_policy_server)
# DDS-Security (docs/security.md): a hostile participant for the attack tests, and the secured-fleet tests.
add_executable(security_probe security_probe.cpp)
target_link_libraries(security_probe PRIVATE casrl::transport casrl::config casrl::rl casrl::security CLI11::CLI11 fmt::fmt)
casrl_warnings(security_probe)
target_compile_options(security_probe PRIVATE -Wno-null-dereference)
casrl_add_test(security_test SOURCES security_test.cpp LIBS casrl::transport casrl::config casrl::security casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(security_test casrl_cli casrl_learner casrl_worker security_probe)
# A secured policy server and its clients: robots, unsecured and ungranted clients, casrl robots / ckpt pull --secure.
casrl_add_test(security_serve_test SOURCES security_serve_test.cpp
  LIBS casrl_policy_core casrl::eval casrl::rl casrl::transport casrl::config casrl::security casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(security_serve_test casrl_cli casrl_learner casrl_worker casrl_policy_server)
# A fleet on a private single-node Slurm cluster (munge + slurmctld + slurmd in a temp dir, random ports):
# fleet submit, a killed worker restarted in the allocation, fleet status, requeue -> resume, scancel ->
# checkpoint, nothing left. Needs root and the Slurm packages of deploy/debian-packages.txt, else it skips (77).
add_test(NAME slurm_fleet COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_fleet_test.sh $<TARGET_FILE:casrl_cli>)
set_tests_properties(slurm_fleet PROPERTIES LABELS integration SKIP_RETURN_CODE 77 TIMEOUT 240
  RESOURCE_LOCK casrl_fleet)
# `casrl health` against a live learner and worker (fresh, stopped with SIGSTOP = stale, absent).
casrl_add_test(health_test SOURCES health_test.cpp LIBS casrl::transport casrl::core LABELS integration LOCK casrl_fleet)
add_dependencies(health_test casrl_cli casrl_learner casrl_worker)
# `casrl deploy k8s`: rendered manifests parse and agree with each other, the QoS file and the configuration.
casrl_add_test(deploy_k8s_test SOURCES deploy_k8s_test.cpp LIBS casrl::config casrl::transport casrl::core nlohmann_json::nlohmann_json
  LABELS integration)
add_dependencies(deploy_k8s_test casrl_cli)
# `cmake --install` into a temp prefix: the tool runs from there and finds its processes and data files.
add_test(NAME install_prefix COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(install_prefix PROPERTIES LABELS integration TIMEOUT 120)
# Learning progress from a fleet: outcomes and the fixed evaluation in learner_log.csv and the checkpoint,
# `casrl plot` of a fleet run, and the processes' own --metrics endpoints scraped.
casrl_add_test(fleet_progress_test SOURCES fleet_progress_test.cpp LIBS casrl_policy_core casrl::transport casrl::config casrl::core
  LABELS integration
  LOCK casrl_fleet)
add_dependencies(fleet_progress_test casrl_cli casrl_learner casrl_worker casrl_policy_server)
# One shared option block: the --help of every process shows it the same way.
casrl_add_test(process_options_test SOURCES process_options_test.cpp LABELS integration)
add_dependencies(process_options_test casrl_cli casrl_learner casrl_worker casrl_policy_server)
