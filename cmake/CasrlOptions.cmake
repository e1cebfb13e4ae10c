# Compiler settings shared by every casrl target.
# Bit-exact agreement with the reference simulator needs no FMA contraction (spec 1.11); Eigen still
# uses explicit FMA intrinsics in its kernels, which is not contraction.
add_compile_options(-ffp-contract=off)
# CASRL_ISA: the instruction set of this tree. Release builds must run on any x86-64 machine with AVX2 (x86-64-v3);
# x86-64-v4 (AVX-512) is the training variant a v3 build hands `casrl train` and the learner to on CPUs that have
# it (CASRL_ISA_VARIANT_OF, below); native is -march=native.
if(CASRL_NATIVE)
  set(CASRL_ISA native)
endif()
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  if(NOT CASRL_ISA MATCHES "^(x86-64-v3|x86-64-v4|native)$")
    message(FATAL_ERROR "CASRL_ISA must be x86-64-v3, x86-64-v4 or native, not '${CASRL_ISA}'")
  endif()
  add_compile_options(-march=${CASRL_ISA})
  if(NOT CASRL_ISA STREQUAL "x86-64-v3")
    # Other instruction sets bring g++ 12 false positives the AVX2 build does not see (inside its own
    # avx512fintrin.h, under Eigen; a null dereference in std::string): as errors they stopped every
    # AVX-512 build. They stay warnings there; the portable build keeps -Werror. The most frequent, "'__Y' may be
    # used uninitialized" from the `__Y = __Y` idiom of avx512fintrin.h (over a thousand per build), is off.
    set(CASRL_WERROR OFF)
    add_compile_options(-Wno-maybe-uninitialized)
  endif()
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g -DNDEBUG")

# casrl_target(<target>): warnings (as errors) on our own code only.
function(casrl_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
    -Wcast-align -Wunused -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2
    -Wimplicit-fallthrough)
  if(CASRL_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# casrl_hot_path(<target>): -O3 for a target whose loops carry training and acting (in optimised builds). g++ 12's
# -O2 vectorises only loops that need no epilogue or run-time check; -O3 does the rest (measured: docs/benchmarks.md,
# session 11). -ffp-contract=off and no -ffast-math, so the results are the same bits.
# At -O3 g++ 12 also reports its own library code: std::string's memcpy (-Wrestrict, GCC bug 105329) and
# std::vector's construction (-Wnull-dereference, as in CLI11 below); -Werror would make them fatal.
function(casrl_hot_path target)
  target_compile_options(${target} PRIVATE "$<$<CONFIG:Release,RelWithDebInfo>:-O3;-Wno-restrict;-Wno-null-dereference>")
endfunction()

# casrl_library(<name> SOURCES ... DEPS ...): one small library per component of common/.
# Headers are included as "<component>/<header>.h" relative to common/.
function(casrl_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(casrl_${name} STATIC ${ARG_SOURCES})
  add_library(casrl::${name} ALIAS casrl_${name})
  target_include_directories(casrl_${name} PUBLIC ${PROJECT_SOURCE_DIR}/common)
  target_link_libraries(casrl_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  casrl_warnings(casrl_${name})
endfunction()

# casrl_process(<name> EXE <output name> SERVICE <sources> MAIN <main.cpp>): a process folder = a service library
# (casrl_<name>_service, linked by tests or other mains) and a thin executable.
function(casrl_process name)
  cmake_parse_arguments(ARG "" "EXE;MAIN" "SERVICE;DEPS" ${ARGN})
  add_library(casrl_${name}_service STATIC ${ARG_SERVICE})
  target_link_libraries(casrl_${name}_service PUBLIC ${ARG_DEPS} PRIVATE spdlog::spdlog fmt::fmt)
  casrl_warnings(casrl_${name}_service)
  add_executable(casrl_${name} ${ARG_MAIN})
  set_target_properties(casrl_${name} PROPERTIES OUTPUT_NAME ${ARG_EXE})
  target_link_libraries(casrl_${name} PRIVATE casrl_${name}_service CLI11::CLI11 spdlog::spdlog)
  casrl_warnings(casrl_${name})
  # g++ 12 reports a false null dereference inside CLI11::detail::split (inlined std::vector code).
  target_compile_options(casrl_${name} PRIVATE -Wno-null-dereference)
endfunction()

# The tsan preset loads a Fast DDS built with -fsanitize=thread (deploy/tsan-fastdds.sh, the same Debian source and
# options as the packaged libfastrtps2.9, so the same headers and ABI) instead of Debian's uninstrumented one, so
# TSan sees Fast DDS's own locks and atomics. Headers stay Debian's; only the run-time search path changes (an rpath
# ahead of the system directories), so the tsan tree builds from the same ccache entries either way. Re-run
# `cmake --preset tsan` after installing the prefix (the rpath is set when the executables are linked).
set(CASRL_TSAN_FASTDDS "" CACHE PATH "Prefix of a ThreadSanitizer-instrumented Fast DDS (deploy/tsan-fastdds.sh)")
if(CASRL_TSAN_FASTDDS)
  # The suppressions the test preset hands to TSan (TSAN_OPTIONS=suppressions=build/tsan/tsan.supp).
  file(READ "${PROJECT_SOURCE_DIR}/tests/tsan.supp" _casrl_supp)
  if(EXISTS "${CASRL_TSAN_FASTDDS}/.casrl-tsan-done" AND EXISTS "${CASRL_TSAN_FASTDDS}/lib/libfastrtps.so.2.9")
    list(APPEND CMAKE_BUILD_RPATH "${CASRL_TSAN_FASTDDS}/lib")
    message(STATUS "casrl: executables load the TSan-instrumented Fast DDS in ${CASRL_TSAN_FASTDDS}/lib")
  else()
    message(WARNING "casrl: no instrumented Fast DDS in ${CASRL_TSAN_FASTDDS} (run deploy/tsan-fastdds.sh, then "
                    "re-run cmake); linking Debian's libfastrtps, whose internal hand-overs TSan reports as races")
    file(READ "${PROJECT_SOURCE_DIR}/tests/tsan-debian-fastdds.supp" _casrl_supp_debian)
    string(APPEND _casrl_supp "${_casrl_supp_debian}")
  endif()
  file(WRITE "${CMAKE_BINARY_DIR}/tsan.supp" "${_casrl_supp}")
  # Preloaded by the test preset: makes the timed locks of libstdc++ (pthread_mutex_clocklock) visible to GCC 12's TSan.
  add_library(casrl_tsan_clocklock SHARED "${PROJECT_SOURCE_DIR}/tests/tsan/clocklock_shim.cpp")
  # Not instrumented: it is also preloaded into the shells, discovery servers and tools the tests start.
  # Nor linked against libtsan (CMAKE_CXX_FLAGS' -fsanitize=thread also reaches the link line): an uninstrumented
  # program that loads libtsan late crashes (fast-discovery-server segfaulted, so netns_fleet failed under TSan).
  target_compile_options(casrl_tsan_clocklock PRIVATE -fno-sanitize=thread)
  target_link_options(casrl_tsan_clocklock PRIVATE -fno-sanitize=thread)
  set_target_properties(casrl_tsan_clocklock PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/tests/tsan.supp"
               "${PROJECT_SOURCE_DIR}/tests/tsan-debian-fastdds.supp")
endif()
