# The x86-64-v4 (AVX-512) copies of `casrl` and `casrl-learner` that a portable (x86-64-v3) release tree carries
# beside its own executables: they exec the copy for training on CPUs that have AVX-512 (common/core/isa_variant.h;
# ~1.2x the samples/s, docs/benchmarks.md, session 12). The copy is the same sources built as a nested tree
# (build/<preset>/isa-v4) with CASRL_ISA=x86-64-v4; only the two executables are built there.
#   CASRL_ISA_VARIANTS=AUTO  build the copies when this machine has AVX-512 (so that they can be tested here)
#                     ON     always;  OFF  never (the default; the release preset says AUTO, and only x86-64-v3 trees
#                            build copies, so the native preset that inherits it builds none)
set(CASRL_ISA_VARIANTS "OFF" CACHE STRING "Build the x86-64-v4 training copies: AUTO (if this CPU has AVX-512), ON or OFF")
set(CASRL_ISA_VARIANT_OF "" CACHE PATH "Internal: the v3 tree whose x86-64-v4 copies this tree builds")

function(casrl_host_has_x86_64_v4 out)
  set(has FALSE)
  if(EXISTS /proc/cpuinfo)
    file(STRINGS /proc/cpuinfo flags REGEX "^flags" LIMIT_COUNT 1)
    set(has TRUE)
    foreach(f avx512f avx512bw avx512cd avx512dq avx512vl)
      if(NOT flags MATCHES " ${f}( |$)")
        set(has FALSE)
      endif()
    endforeach()
  endif()
  set(${out} ${has} PARENT_SCOPE)
endfunction()

# CASRL_ISA_V4_COPIES: whether this tree builds the copies (tests expect them then).
set(CASRL_ISA_V4_COPIES OFF)
if(NOT CASRL_ISA_VARIANT_OF)
  if(CASRL_ISA_VARIANTS STREQUAL "ON")
    set(CASRL_ISA_V4_COPIES ON)
  elseif(CASRL_ISA_VARIANTS STREQUAL "AUTO")
    casrl_host_has_x86_64_v4(CASRL_ISA_V4_COPIES)
  elseif(NOT CASRL_ISA_VARIANTS STREQUAL "OFF")
    message(FATAL_ERROR "CASRL_ISA_VARIANTS must be AUTO, ON or OFF, not '${CASRL_ISA_VARIANTS}'")
  endif()
  if(CASRL_ISA_V4_COPIES AND NOT CASRL_ISA STREQUAL "x86-64-v3")
    message(STATUS "casrl: no x86-64-v4 copies in a ${CASRL_ISA} tree")
    set(CASRL_ISA_V4_COPIES OFF)
  endif()
endif()

# Called once every target exists (end of the top-level CMakeLists.txt).
function(casrl_isa_variant_targets)
  if(CASRL_ISA_VARIANT_OF)
    # This is the nested tree: its two executables go beside the v3 ones, with the suffix exec_isa_variant looks for.
    set_target_properties(casrl_cli PROPERTIES OUTPUT_NAME casrl.x86-64-v4
                          RUNTIME_OUTPUT_DIRECTORY "${CASRL_ISA_VARIANT_OF}/tools/cli")
    set_target_properties(casrl_learner PROPERTIES OUTPUT_NAME casrl-learner.x86-64-v4
                          RUNTIME_OUTPUT_DIRECTORY "${CASRL_ISA_VARIANT_OF}/learner")
    return()
  endif()
  if(NOT CASRL_ISA_V4_COPIES)
    return()
  endif()
  message(STATUS "casrl: building the x86-64-v4 training copies in ${CMAKE_BINARY_DIR}/isa-v4")
  include(ExternalProject)
  set(_casrl_v4_targets casrl_cli casrl_learner)
  if(CMAKE_GENERATOR MATCHES "Makefiles")
    set(_casrl_v4_build $(MAKE) ${_casrl_v4_targets})  # a recursive make shares the outer build's -j job slots
  else()
    set(_casrl_v4_build ${CMAKE_COMMAND} --build <BINARY_DIR> --target ${_casrl_v4_targets})
  endif()
  ExternalProject_Add(casrl_isa_v4
    SOURCE_DIR "${PROJECT_SOURCE_DIR}"
    BINARY_DIR "${CMAKE_BINARY_DIR}/isa-v4"
    CMAKE_ARGS -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE} -DCASRL_ISA=x86-64-v4 -DCASRL_ISA_VARIANTS=OFF
               -DCASRL_BUILD_BENCH=OFF -DCASRL_ISA_VARIANT_OF=${CMAKE_BINARY_DIR}
    BUILD_COMMAND ${_casrl_v4_build}
    BUILD_ALWAYS ON
    INSTALL_COMMAND ""
    BUILD_BYPRODUCTS "${CMAKE_BINARY_DIR}/tools/cli/casrl.x86-64-v4" "${CMAKE_BINARY_DIR}/learner/casrl-learner.x86-64-v4")
  include(GNUInstallDirs)
  install(PROGRAMS "${CMAKE_BINARY_DIR}/tools/cli/casrl.x86-64-v4" "${CMAKE_BINARY_DIR}/learner/casrl-learner.x86-64-v4"
          DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()
