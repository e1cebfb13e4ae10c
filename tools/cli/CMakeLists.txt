# The `casrl` command-line tool. Each subcommand lives in its own cmd_*.cpp.
add_executable(casrl_cli main.cpp cli_util.cpp cmd_eval.cpp cmd_bench.cpp cmd_train.cpp cmd_bc.cpp cmd_nn.cpp cmd_ckpt.cpp cmd_plot.cpp cmd_energy.cpp cmd_demo.cpp cmd_fleet.cpp cmd_monitor.cpp cmd_bench_dds.cpp
  cmd_testcases.cpp cmd_chaos.cpp netns_hosts.cpp cmd_serve.cpp cmd_robots.cpp cmd_bench_serve.cpp cmd_security.cpp cmd_fleet_submit.cpp cmd_health.cpp cmd_deploy_k8s.cpp)
set_target_properties(casrl_cli PROPERTIES OUTPUT_NAME casrl)
target_link_libraries(casrl_cli PRIVATE casrl::core casrl::snn casrl::sim casrl::eval casrl::rl casrl::config casrl::transport casrl::metrics casrl_policy_core casrl::security CLI11::CLI11 spdlog::spdlog
  nlohmann_json::nlohmann_json)
# The fleet launcher starts these; build them with the CLI (not in the nested x86-64-v4 tree, which builds only
# the CLI and the learner: cmake/CasrlIsaVariant.cmake).
if(NOT CASRL_ISA_VARIANT_OF)
  add_dependencies(casrl_cli casrl_learner casrl_worker casrl_policy_server)
endif()
target_compile_definitions(casrl_cli PRIVATE CASRL_DEFAULT_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
  CASRL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
casrl_warnings(casrl_cli)
# `cmake --install` / `./casrl install PREFIX`: the CLI and the two processes it launches, side by side in bin/
# (find_sibling_exe looks there first). The process folders stay free of install logic.
include(GNUInstallDirs)
install(TARGETS casrl_cli casrl_learner casrl_worker RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# Under ThreadSanitizer g++ 12 reports the same false null dereference inside CLI11::detail::split as in the mains.
if(CMAKE_CXX_FLAGS MATCHES "sanitize=thread")
  target_compile_options(casrl_cli PRIVATE -Wno-null-dereference)
endif()
