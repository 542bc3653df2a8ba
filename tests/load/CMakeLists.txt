# The load tester's own pieces (its end-to-end runs are in tests/integration/load_test.cpp).
add_executable(test_load latency_histogram_test.cpp)
target_link_libraries(test_load PRIVATE handcast_load GTest::gtest_main handcast_warnings)
handcast_discover_tests(test_load LABELS unit)
