find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per module, mirroring server/<module>/ in tests/unit/<module>/.
function(handcast_unit_test module)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/${module}/*.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(test_${module} ${sources})
  target_link_libraries(test_${module} PRIVATE ${ARGN} GTest::gtest_main handcast_warnings)
  target_include_directories(test_${module} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(test_${module} PRIVATE
    HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
    HANDCAST_SHARED_DATA_DIR="${HANDCAST_SOURCE_DIR}/../shared/data")
  gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
endfunction()

if(HANDCAST_BUILD_TESTS)
  handcast_unit_test(core handcast_core)
  handcast_unit_test(mesh handcast_mesh)
  handcast_unit_test(rig handcast_rig)
  handcast_unit_test(pose handcast_pose)
  handcast_unit_test(weights handcast_weights handcast_pose handcast_skin)
  handcast_unit_test(skin handcast_skin handcast_pose handcast_weights)
  foreach(later subdiv wrinkle deform source codec protocol net session stream cluster)
    if(TARGET handcast_${later})
      if(later STREQUAL "subdiv")
        handcast_unit_test(${later} handcast_${later} handcast_rig)
      elseif(later STREQUAL "net")
        handcast_unit_test(${later} handcast_${later})
        target_compile_definitions(test_net PRIVATE BOOST_ASIO_NO_DEPRECATED)
      elseif(later STREQUAL "deform")
        handcast_unit_test(${later} handcast_${later} handcast_rig)
      elseif(later STREQUAL "codec")
        # The round trips encode real deformed hand frames; the grid fixture reads Draco's own
        # quantised integers (handcast_draco).
        handcast_unit_test(${later} handcast_${later} handcast_deform handcast_rig handcast_draco)
      elseif(later STREQUAL "wrinkle")
        # The finger test skins a real rig (heat weights, DQS) before wrinkling it.
        handcast_unit_test(${later} handcast_${later} handcast_rig handcast_pose handcast_skin
                           handcast_weights)
      else()
        handcast_unit_test(${later} handcast_${later})
      endif()
    endif()
  endforeach()
  # MetricsWriter's text through a real Prometheus parser: metrics_exposition writes hostile
  # label values and help, tests/support/parse_metrics.py (the Prometheus Python client) reads
  # them back byte for byte. Debian's python3 first: scripts/setup.sh --tests installs its
  # python3-prometheus-client. Without the module, or without python3, the test fails.
  add_executable(metrics_exposition support/metrics_exposition.cpp)
  target_link_libraries(metrics_exposition PRIVATE handcast_core handcast_warnings)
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
  if(TARGET handcast_load)
    add_subdirectory(load)
  endif()
  add_subdirectory(blender)
  if(TARGET handcast-server AND TARGET handcast-view)
    add_subdirectory(integration)
  endif()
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
endif()

# The browser viewer in Debian's chromium against the real server (tests/web/viewer.test.mjs).
# It reports itself skipped (exit status 77) without chromium (scripts/setup.sh --tests installs
# it), playwright-core or the built viewer (scripts/setup.sh builds clients/web/dist). It starts
# a server and a browser, so it runs alone. Screenshots: <build>/test-artifacts/web/.
if(HANDCAST_BUILD_TESTS AND HANDCAST_NODE AND TARGET handcast-server)
  add_test(NAME web_viewer
    COMMAND ${HANDCAST_NODE} ${HANDCAST_SOURCE_DIR}/tests/web/viewer.test.mjs
            --server $<TARGET_FILE:handcast-server> --artifacts ${CMAKE_BINARY_DIR}/test-artifacts/web)
  set_tests_properties(web_viewer PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)
  # The same page served by an edge node fed over NATS by a compute node (tests/web/edge.test.mjs).
  add_test(NAME web_viewer_edge
    COMMAND ${HANDCAST_NODE} ${HANDCAST_SOURCE_DIR}/tests/web/edge.test.mjs --server $<TARGET_FILE:handcast-server>)
  set_tests_properties(web_viewer_edge PROPERTIES LABELS web SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL TRUE)
endif()

# The documented local cluster (scripts/cluster.sh --check): 3 NATS nodes, 2 compute nodes, 3
# edges on loopback; every edge must list both compute nodes' streams and deliver frames of each.
# Ports moved below the ephemeral range, away from the defaults a developer may be using.
if(HANDCAST_BUILD_TESTS AND TARGET handcast-server AND TARGET handcast-view)
  add_test(NAME cluster_script_check COMMAND ${HANDCAST_SOURCE_DIR}/scripts/cluster.sh --check)
  set_tests_properties(cluster_script_check PROPERTIES LABELS integration TIMEOUT 180 RUN_SERIAL TRUE
    ENVIRONMENT "BUILD_DIR=${CMAKE_BINARY_DIR};BASE_PORT=24090;NATS_PORT=24222;LOG_DIR=${CMAKE_BINARY_DIR}/test-artifacts/cluster")
endif()

# Test binaries that check "allocates nothing" link the counting operator new.
foreach(t test_subdiv test_deform)
  if(TARGET ${t})
    target_sources(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support/allocation_counter.cpp)
  endif()
endforeach()

# The skinning tests once more on the portable scalar path (the default run takes AVX2 where
# the CPU has it), so both paths are held to the same assertions.
if(HANDCAST_BUILD_TESTS AND TARGET test_skin)
  add_test(NAME skin_scalar_path COMMAND test_skin)
  set_tests_properties(skin_scalar_path PROPERTIES ENVIRONMENT HANDCAST_SKIN_SCALAR=1 LABELS unit)
endif()
