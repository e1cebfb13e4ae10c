# casrl-worker: the rollout worker process (library for the service, thin main).
add_library(casrl_worker_service STATIC worker_service.cpp)
target_link_libraries(casrl_worker_service PUBLIC casrl::rl casrl::config casrl::transport casrl::core
  PRIVATE spdlog::spdlog fmt::fmt)
casrl_warnings(casrl_worker_service)
add_executable(casrl_worker main.cpp)
set_target_properties(casrl_worker PROPERTIES OUTPUT_NAME casrl-worker)
target_link_libraries(casrl_worker PRIVATE casrl_worker_service CLI11::CLI11 spdlog::spdlog)
casrl_warnings(casrl_worker)
# g++ 12 reports a false null dereference inside CLI11::detail::split (inlined std::vector code).
target_compile_options(casrl_worker PRIVATE -Wno-null-dereference)
