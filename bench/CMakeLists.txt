find_package(benchmark REQUIRED)

add_executable(orca_bench orca_bench.cpp)
target_link_libraries(orca_bench PRIVATE casrl::orca benchmark::benchmark)
target_compile_definitions(orca_bench PRIVATE CASRL_SHARED_DIR="${CASRL_SHARED_DIR}")
casrl_warnings(orca_bench)

add_executable(snn_bench snn_bench.cpp)
target_link_libraries(snn_bench PRIVATE casrl::snn casrl::rl benchmark::benchmark)
casrl_warnings(snn_bench)
