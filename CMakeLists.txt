cmake_minimum_required(VERSION 3.25)
project(handcast VERSION 0.1.0 LANGUAGES CXX)

# handcast: joint samples -> pose -> skin -> subdivide -> wrinkle -> encode -> publish.
# One CMake library per module under server/; each links only what is upstream of it, so a
# dependency pointing the wrong way is a link error (see README, "Layout").

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(HANDCAST_WERROR "Treat warnings as errors (CI)" OFF)
option(HANDCAST_BUILD_TESTS "Build unit and integration tests" ON)
option(HANDCAST_BUILD_BENCHMARKS "Build Google Benchmark programs" ON)
option(HANDCAST_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
set(HANDCAST_SANITIZE "" CACHE STRING "Sanitizers: '', 'address,undefined' or 'thread'")
option(HANDCAST_CCACHE "Compile through ccache when it is installed" ON)

# ccache for every build (scripts/setup.sh installs it), unless a launcher is given already
# (-DCMAKE_CXX_COMPILER_LAUNCHER=..., or the environment variable of that name) or HANDCAST_CCACHE
# is OFF. Per language, for C too should a C target appear.
find_program(HANDCAST_CCACHE_PROGRAM ccache)
if(HANDCAST_CCACHE AND HANDCAST_CCACHE_PROGRAM)
  foreach(lang C CXX)
    if(NOT CMAKE_${lang}_COMPILER_LAUNCHER)
      set(CMAKE_${lang}_COMPILER_LAUNCHER ${HANDCAST_CCACHE_PROGRAM})
    endif()
  endforeach()
endif()

if(HANDCAST_SANITIZE)
  add_compile_options(-fsanitize=${HANDCAST_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${HANDCAST_SANITIZE})
  # GCC's sanitizer instrumentation makes -Wmaybe-uninitialized fire inside Boost.Beast's
  # headers (boost::optional in the HTTP parser); the release build keeps the warning.
  add_compile_options(-Wno-maybe-uninitialized)
  if(HANDCAST_SANITIZE MATCHES "thread")
    # GCC warns that TSan does not model atomic_thread_fence (Boost.Asio uses it); a warning about
    # the tool, not about our code.
    add_compile_options(-Wno-tsan)
  endif()
endif()

if(HANDCAST_BUILD_FUZZERS)
  # Coverage and sanitizers in every library the fuzzers reach; the fuzzer targets add the
  # libFuzzer main themselves.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Warnings go on our targets only (not on third-party headers, which are SYSTEM).
add_library(handcast_warnings INTERFACE)
target_compile_options(handcast_warnings INTERFACE -Wall -Wextra -Wshadow -Wnon-virtual-dtor
                       -Wpedantic $<$<BOOL:${HANDCAST_WERROR}>:-Werror>)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(HandcastDependencies)

# Shared data paths baked into binaries as defaults (overridable at run time).
set(HANDCAST_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR})

add_subdirectory(server)
add_subdirectory(protocol/cpp)
add_subdirectory(clients/cli)
add_subdirectory(clients/load)
if(HANDCAST_BUILD_TESTS OR HANDCAST_BUILD_BENCHMARKS OR HANDCAST_BUILD_FUZZERS)
  enable_testing()
  add_subdirectory(tests)
endif()

# `format`: clang-format (.clang-format, Google style) over all our C++, the files scripts/test.sh
# checks first (clang-format --dry-run -Werror; CI fails on any finding).
find_program(CLANG_FORMAT clang-format)
if(CLANG_FORMAT)
  file(GLOB_RECURSE HANDCAST_FORMAT_SOURCES CONFIGURE_DEPENDS
       ${CMAKE_CURRENT_SOURCE_DIR}/server/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/server/*.h
       ${CMAKE_CURRENT_SOURCE_DIR}/protocol/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/protocol/*.h
       ${CMAKE_CURRENT_SOURCE_DIR}/clients/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/clients/*.h
       ${CMAKE_CURRENT_SOURCE_DIR}/tests/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/tests/*.h)
  add_custom_target(format COMMAND ${CLANG_FORMAT} -i ${HANDCAST_FORMAT_SOURCES}
                    COMMENT "clang-format (Google style) over server/, protocol/, clients/ and tests/")
endif()
