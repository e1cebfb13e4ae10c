cmake_minimum_required(VERSION 3.25)
project(casrl VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CASRL_NATIVE "Tune for this CPU (-march=native) instead of portable x86-64 + AVX2" OFF)
option(CASRL_WERROR "Treat warnings in casrl's own code as errors" ON)
option(CASRL_BUILD_BENCH "Build the benchmarks in bench/" ON)

include(cmake/CasrlOptions.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
# Fast DDS 2.9 (Debian: libfastrtps-dev, fastddsgen); the IDL is generated at build time.
find_package(fastcdr REQUIRED)
find_package(foonathan_memory REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
find_program(FASTDDSGEN fastddsgen REQUIRED)
# cpp-httplib (Debian: libcpp-httplib-dev, a compiled library) for `casrl monitor --prometheus`.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

enable_testing()
include(CTest)

add_subdirectory(idl)
add_subdirectory(common)
add_subdirectory(learner)
add_subdirectory(rollout_worker)
add_subdirectory(tools)
add_subdirectory(tests)
if(CASRL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
