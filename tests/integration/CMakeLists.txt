# Integration tests: the real server binary on ephemeral loopback ports, the real clients.
# The cluster tests start Debian's nats-server (scripts/setup.sh installs it).
# Label tsan: also run under ThreadSanitizer (scripts/test.sh), the server and cluster nodes
# built with it; the load tester's runs are not.
find_program(HANDCAST_NATS_SERVER nats-server)
if(NOT HANDCAST_NATS_SERVER)
  set(HANDCAST_NATS_SERVER nats-server)
endif()
# Debian's python3 first (it has python3-prometheus-client; the /metrics test parses with it).
find_program(HANDCAST_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(HANDCAST_PYTHON3 python3)
add_executable(test_integration server_test.cpp)
target_link_libraries(test_integration PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json Threads::Threads handcast_warnings
                      handcast_client_transport handcast_codec handcast_pose handcast_rig)
target_include_directories(test_integration PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_integration PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  HANDCAST_SERVER_BIN="$<TARGET_FILE:handcast-server>"
  HANDCAST_VIEW_BIN="$<TARGET_FILE:handcast-view>"
  HANDCAST_SEND_BIN="$<TARGET_FILE:handcast-send>"
  HANDCAST_PYTHON3="${HANDCAST_PYTHON3}")
add_dependencies(test_integration handcast-server handcast-view handcast-send)
handcast_discover_tests(test_integration LABELS integration tsan PROPERTIES TIMEOUT 120)

# TLS on both ports (certificates made by openssl in the test): every client, the refusals,
# SIGHUP reload. Its own executable: it runs handcast-load too, which is not built with TSan.
add_executable(test_tls_integration tls_test.cpp)
target_link_libraries(test_tls_integration PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json Threads::Threads
                      handcast_warnings handcast_client_transport handcast_codec)
target_include_directories(test_tls_integration PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_tls_integration PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  HANDCAST_SERVER_BIN="$<TARGET_FILE:handcast-server>"
  HANDCAST_VIEW_BIN="$<TARGET_FILE:handcast-view>"
  HANDCAST_SEND_BIN="$<TARGET_FILE:handcast-send>"
  HANDCAST_LOAD_BIN="$<TARGET_FILE:handcast-load>")
add_dependencies(test_tls_integration handcast-server handcast-view handcast-send handcast-load)
handcast_discover_tests(test_tls_integration LABELS integration PROPERTIES TIMEOUT 120)

# handcast-load against the real server (its own executable: not run under ThreadSanitizer).
add_executable(test_load_integration load_test.cpp)
target_link_libraries(test_load_integration PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json Threads::Threads
                      handcast_warnings)
target_include_directories(test_load_integration PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_load_integration PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  HANDCAST_LOAD_BIN="$<TARGET_FILE:handcast-load>"
  HANDCAST_SERVER_BIN="$<TARGET_FILE:handcast-server>")
add_dependencies(test_load_integration handcast-server handcast-load)
handcast_discover_tests(test_load_integration LABELS integration PROPERTIES TIMEOUT 120)

# The cluster's fault tests: several nats-server and handcast-server processes each, and frame
# counts over seconds, so they run alone (RUN_SERIAL), not beside the other integration tests.
# All but the stalled-edge test also run under ThreadSanitizer: it counts level-2 frames a
# second, which a TSan-built compute node cannot make at 60 Hz; the two discoveries split the
# executable's tests by a gtest filter.
add_executable(test_cluster_integration cluster_test.cpp)
target_link_libraries(test_cluster_integration PRIVATE GTest::gtest_main Threads::Threads handcast_warnings
                      handcast_client_transport handcast_codec)
target_include_directories(test_cluster_integration PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_cluster_integration PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  HANDCAST_SERVER_BIN="$<TARGET_FILE:handcast-server>"
  HANDCAST_NATS_SERVER_BIN="${HANDCAST_NATS_SERVER}")
add_dependencies(test_cluster_integration handcast-server)
set(stalled_edge "Cluster.AStalledEdge*")
handcast_discover_tests(test_cluster_integration TEST_FILTER "-${stalled_edge}" LABELS integration tsan
                        PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
handcast_discover_tests(test_cluster_integration TEST_FILTER "${stalled_edge}" LABELS integration
                        PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
