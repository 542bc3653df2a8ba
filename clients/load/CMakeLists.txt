# handcast-load: the load and latency tester (many viewers, optional publishers, one process).
add_library(handcast_load STATIC latency_histogram.cpp load_run.cpp load_report.cpp)
target_include_directories(handcast_load PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(handcast_load PUBLIC handcast_client_transport handcast_client_samples handcast_codec
                      nlohmann_json::nlohmann_json PRIVATE handcast_warnings)

add_executable(handcast-load handcast_load.cpp)
target_link_libraries(handcast-load PRIVATE handcast_load CLI11::CLI11 handcast_warnings)
target_compile_definitions(handcast-load PRIVATE HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}")
