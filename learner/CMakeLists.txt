# casrl-learner: the learner process (library for the service, thin main).
add_library(casrl_learner_service STATIC learner_service.cpp)
target_link_libraries(casrl_learner_service PUBLIC casrl::rl casrl::config casrl::transport casrl::core
  PRIVATE spdlog::spdlog fmt::fmt)
casrl_warnings(casrl_learner_service)
add_executable(casrl_learner main.cpp)
set_target_properties(casrl_learner PROPERTIES OUTPUT_NAME casrl-learner)
target_link_libraries(casrl_learner PRIVATE casrl_learner_service CLI11::CLI11 spdlog::spdlog)
casrl_warnings(casrl_learner)
# g++ 12 reports a false null dereference inside CLI11::detail::split (inlined std::vector code).
target_compile_options(casrl_learner PRIVATE -Wno-null-dereference)
