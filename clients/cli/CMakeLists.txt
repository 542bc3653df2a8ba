# Command-line clients: handcast-view (subscribe, decode, report) and handcast-send (publish).
add_library(handcast_client_transport STATIC client_transport.cpp)
target_include_directories(handcast_client_transport PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(handcast_client_transport PUBLIC handcast_protocol Threads::Threads PRIVATE OpenSSL::SSL handcast_warnings)

# Samples a client publishes from a file (the load tester's publishers).
add_library(handcast_client_samples STATIC publish_samples.cpp)
target_include_directories(handcast_client_samples PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(handcast_client_samples PUBLIC handcast_core PRIVATE handcast_source handcast_rig handcast_pose handcast_warnings)

add_executable(handcast-view handcast_view.cpp)
target_link_libraries(handcast-view PRIVATE handcast_client_transport handcast_codec handcast_mesh CLI11::CLI11
                      nlohmann_json::nlohmann_json handcast_warnings)

add_executable(handcast-send handcast_send.cpp)
target_link_libraries(handcast-send PRIVATE handcast_client_transport handcast_source CLI11::CLI11 handcast_warnings)
target_compile_definitions(handcast-send PRIVATE HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}")
