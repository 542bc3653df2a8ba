find_package(GTest REQUIRED)
include(GoogleTest)

# ctest labels: unit (tests/unit, tests/load, the JavaScript protocol tests), cli, integration,
# web, blender, and tsan on the tests scripts/test.sh runs under ThreadSanitizer. A label with an
# aggregate target <label>_tests (unit_tests, tsan_tests) has every executable that carries it
# as a dependency, so `cmake --build --target tsan_tests` builds what `ctest -L tsan` runs.
if(HANDCAST_BUILD_TESTS)
  add_custom_target(unit_tests)
  add_custom_target(tsan_tests)
endif()

# gtest_discover_tests with LABELS (several allowed) and PROPERTIES (single values), and the
# executable added to its labels' aggregate targets. [TEST_FILTER] discovers part of the
# executable (a gtest filter), so one executable's tests can carry different labels;
# [WORKING_DIRECTORY] as gtest_discover_tests's.
# CMake 3.25's gtest_discover_tests flattens a list given in PROPERTIES (LABELS "unit;tsan" sets
# LABELS to unit and a property named tsan), so the labels are set by a script ctest reads after
# the discovered tests (TEST_LIST names them).
function(handcast_discover_tests target)
  cmake_parse_arguments(D "" "TEST_FILTER;WORKING_DIRECTORY" "LABELS;PROPERTIES" ${ARGN})
  get_property(n TARGET ${target} PROPERTY HANDCAST_DISCOVERY_COUNT)
  math(EXPR n "${n} + 1")
  set_property(TARGET ${target} PROPERTY HANDCAST_DISCOVERY_COUNT ${n})
  set(list ${target}_${n}_TESTS)
  set(options "")
  if(D_TEST_FILTER)
    list(APPEND options TEST_FILTER "${D_TEST_FILTER}")
  endif()
  if(D_WORKING_DIRECTORY)
    list(APPEND options WORKING_DIRECTORY "${D_WORKING_DIRECTORY}")
  endif()
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 ${options} TEST_LIST ${list}
                       PROPERTIES ${D_PROPERTIES})
  set(script ${CMAKE_CURRENT_BINARY_DIR}/${list}_labels.cmake)
  file(CONFIGURE OUTPUT ${script} CONTENT
       "if(${list})\n  set_tests_properties(\${${list}} PROPERTIES LABELS \"${D_LABELS}\")\nendif()\n"
       @ONLY)
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${script})
  foreach(label IN LISTS D_LABELS)
    if(TARGET ${label}_tests)
      add_dependencies(${label}_tests ${target})
    endif()
  endforeach()
endfunction()

# A test whose program is not installed (Blender, node): it reports itself skipped (exit status
# 77), or fails when HANDCAST_REQUIRE_ASSETS=1 is in the environment (scripts/test.sh sets it), as
# the tests' own asset checks do (support/assets.h, tests/web/*.mjs, tests/blender/*.py).
function(handcast_unavailable_test name reason)
  add_test(NAME ${name} COMMAND sh -c [[echo "$1"; [ "$HANDCAST_REQUIRE_ASSETS" = 1 ] && exit 1; exit 77]]
                                sh "${reason}")
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77)
endfunction()

# One test executable per module, test_<module>, mirroring server/<module>/ in
# tests/unit/<module>/: every .cpp there. Each module's folder declares its own executable with
#   handcast_unit_test(<module> DEPS <libraries>... [DEFINITIONS <defs>...] [LABELS <extra>...]
#                      [COUNTS_ALLOCATIONS])
# (label unit always; COUNTS_ALLOCATIONS links the counting operator new of
# support/allocation_counter.cpp, for tests that check "allocates nothing").
set(HANDCAST_TESTS_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(HANDCAST_TESTS_BINARY_DIR ${CMAKE_CURRENT_BINARY_DIR})
function(handcast_unit_test module)
  cmake_parse_arguments(T "COUNTS_ALLOCATIONS" "" "DEPS;DEFINITIONS;LABELS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  if(NOT sources)
    message(FATAL_ERROR "handcast_unit_test(${module}): no .cpp in ${CMAKE_CURRENT_SOURCE_DIR}")
  endif()
  if(T_COUNTS_ALLOCATIONS)
    list(APPEND sources ${HANDCAST_TESTS_DIR}/support/allocation_counter.cpp)
  endif()
  add_executable(test_${module} ${sources})
  # Built and run in <build>/tests/, where they have always been.
  set_target_properties(test_${module} PROPERTIES
                        RUNTIME_OUTPUT_DIRECTORY ${HANDCAST_TESTS_BINARY_DIR})
  target_link_libraries(test_${module} PRIVATE ${T_DEPS} GTest::gtest_main handcast_warnings)
  target_include_directories(test_${module} PRIVATE ${HANDCAST_TESTS_DIR})
  target_compile_definitions(test_${module} PRIVATE
    HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
    HANDCAST_SHARED_DATA_DIR="${HANDCAST_SOURCE_DIR}/../shared/data"
    ${T_DEFINITIONS})
  handcast_discover_tests(test_${module} LABELS unit ${T_LABELS}
                          WORKING_DIRECTORY ${HANDCAST_TESTS_BINARY_DIR})
endfunction()

if(HANDCAST_BUILD_TESTS)
  # Every module's unit tests, in the order of server/CMakeLists.txt (protocol: protocol/cpp);
  # a new module adds its line here too.
  add_subdirectory(unit/core)
  add_subdirectory(unit/mesh)
  add_subdirectory(unit/rig)
  add_subdirectory(unit/pose)
  add_subdirectory(unit/weights)
  add_subdirectory(unit/skin)
  add_subdirectory(unit/subdiv)
  add_subdirectory(unit/wrinkle)
  add_subdirectory(unit/deform)
  add_subdirectory(unit/source)
  add_subdirectory(unit/codec)
  add_subdirectory(unit/protocol)
  add_subdirectory(unit/net)
  add_subdirectory(unit/session)
  add_subdirectory(unit/stream)
  add_subdirectory(unit/cluster)
  add_subdirectory(unit/app)

  # MetricsWriter's text through a real Prometheus parser: metrics_exposition writes hostile
  # label values and help, tests/support/parse_metrics.py (the Prometheus Python client) reads
  # them back byte for byte. Debian's python3 first: scripts/setup.sh --tests installs its
  # python3-prometheus-client. Without the module, or without python3, the test fails.
  add_executable(metrics_exposition support/metrics_exposition.cpp)
  target_link_libraries(metrics_exposition PRIVATE handcast_core handcast_warnings)
  add_dependencies(unit_tests metrics_exposition)  # the ASan step builds only unit_tests
  find_program(HANDCAST_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
  find_program(HANDCAST_PYTHON3 python3)
  set(python3 ${HANDCAST_PYTHON3})
  if(NOT python3)
    set(python3 python3)
  endif()
  set(exposition ${CMAKE_BINARY_DIR}/test-artifacts/metrics/hostile)
  add_test(NAME metrics_exposition_write
    COMMAND metrics_exposition ${exposition}.prom ${exposition}.expect.json)
  add_test(NAME metrics_prometheus_parser
    COMMAND ${python3} ${HANDCAST_SOURCE_DIR}/tests/support/parse_metrics.py ${exposition}.prom
            --expect ${exposition}.expect.json)
  set_tests_properties(metrics_exposition_write PROPERTIES LABELS unit
                       FIXTURES_SETUP metrics_exposition)
  set_tests_properties(metrics_prometheus_parser PROPERTIES LABELS unit
                       FIXTURES_REQUIRED metrics_exposition)

  add_subdirectory(cli)
  add_subdirectory(load)
  add_subdirectory(blender)
  add_subdirectory(integration)
  add_subdirectory(netns)
endif()

if(HANDCAST_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(HANDCAST_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# The JavaScript protocol codec against the same golden vectors (node's test runner), and the
# vectors themselves against their independent generator.
find_program(HANDCAST_NODE node)
if(HANDCAST_BUILD_TESTS AND HANDCAST_NODE)
  add_test(NAME protocol_js COMMAND ${HANDCAST_NODE} --test ${HANDCAST_SOURCE_DIR}/protocol/js/test/)
  add_test(NAME protocol_vectors_unchanged COMMAND ${HANDCAST_NODE} ${HANDCAST_SOURCE_DIR}/protocol/vectors/generate.mjs --check)
  set_tests_properties(protocol_js protocol_vectors_unchanged PROPERTIES LABELS unit)
elseif(HANDCAST_BUILD_TESTS)
  foreach(t protocol_js protocol_vectors_unchanged)
    handcast_unavailable_test(${t} "node is not installed (scripts/setup.sh installs it)")
    set_tests_properties(${t} PROPERTIES LABELS unit)
  endforeach()
endif()

# The browser viewer in Debian's chromium against the real server (tests/web/viewer.test.mjs).
# It reports itself skipped (exit status 77) without chromium (scripts/setup.sh --tests installs
# it), playwright-core or the built viewer (scripts/setup.sh builds clients/web/dist), and fails
# instead with HANDCAST_REQUIRE_ASSETS=1. It starts a server and a browser, so it runs alone.
# Screenshots: <build>/test-artifacts/web/.
if(HANDCAST_BUILD_TESTS AND HANDCAST_NODE)
  add_test(NAME web_viewer
    COMMAND ${HANDCAST_NODE} ${HANDCAST_SOURCE_DIR}/tests/web/viewer.test.mjs
            --server $<TARGET_FILE:handcast-server> --artifacts ${CMAKE_BINARY_DIR}/test-artifacts/web)
  set_tests_properties(web_viewer PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)
  # The same page served by an edge node fed over NATS by a compute node (tests/web/edge.test.mjs).
  add_test(NAME web_viewer_edge
    COMMAND ${HANDCAST_NODE} ${HANDCAST_SOURCE_DIR}/tests/web/edge.test.mjs --server $<TARGET_FILE:handcast-server>)
  set_tests_properties(web_viewer_edge PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL TRUE)
  # The page served over https chooses wss:// by itself (tests/web/https.test.mjs).
  add_test(NAME web_viewer_https
    COMMAND ${HANDCAST_NODE} ${HANDCAST_SOURCE_DIR}/tests/web/https.test.mjs --server $<TARGET_FILE:handcast-server>)
  set_tests_properties(web_viewer_https PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 120 RUN_SERIAL TRUE)
  # Meshopt updates against Draco ones at level 2: the same vertices, and each one's decode time
  # in the page printed (tests/web/meshopt.test.mjs; the figure of docs/performance.md).
  add_test(NAME web_viewer_meshopt
    COMMAND ${HANDCAST_NODE} ${HANDCAST_SOURCE_DIR}/tests/web/meshopt.test.mjs --server $<TARGET_FILE:handcast-server>)
  set_tests_properties(web_viewer_meshopt PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 240 RUN_SERIAL TRUE)
elseif(HANDCAST_BUILD_TESTS)
  foreach(t web_viewer web_viewer_edge web_viewer_https web_viewer_meshopt)
    handcast_unavailable_test(${t} "node is not installed (scripts/setup.sh installs it)")
    set_tests_properties(${t} PROPERTIES LABELS web)
  endforeach()
endif()

# The documented local cluster (scripts/cluster.sh --check): 3 NATS nodes, 2 compute nodes, 3
# edges on loopback; every edge must list both compute nodes' streams and deliver frames of each.
# Ports moved below the ephemeral range, away from the defaults a developer may be using.
if(HANDCAST_BUILD_TESTS)
  add_test(NAME cluster_script_check COMMAND ${HANDCAST_SOURCE_DIR}/scripts/cluster.sh --check)
  set_tests_properties(cluster_script_check PROPERTIES LABELS integration TIMEOUT 180 RUN_SERIAL TRUE
    ENVIRONMENT "BUILD_DIR=${CMAKE_BINARY_DIR};BASE_PORT=24090;NATS_PORT=24222;LOG_DIR=${CMAKE_BINARY_DIR}/test-artifacts/cluster")
endif()
