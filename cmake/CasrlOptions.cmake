# Compiler settings shared by every casrl target.
# Bit-exact agreement with the reference simulator needs no FMA contraction (spec 1.11); Eigen still
# uses explicit FMA intrinsics in its kernels, which is not contraction.
add_compile_options(-ffp-contract=off)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  if(CASRL_NATIVE)
    add_compile_options(-march=native)
  else()
    # Release builds must run on any x86-64 machine with AVX2.
    add_compile_options(-march=x86-64-v3)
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
