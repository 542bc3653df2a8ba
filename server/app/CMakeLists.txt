# The server executable: configuration, start-up, signals. Everything else lives in modules.
add_library(handcast_app STATIC server_config.cpp)
target_include_directories(handcast_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(handcast_app PUBLIC handcast_stream PRIVATE handcast_warnings spdlog::spdlog)

add_executable(handcast-server handcast_server.cpp)
target_link_libraries(handcast-server PRIVATE handcast_app handcast_compute handcast_edge CLI11::CLI11 spdlog::spdlog handcast_warnings)
target_compile_definitions(handcast-server PRIVATE HANDCAST_DEFAULT_CONFIGS_DIR="${HANDCAST_SOURCE_DIR}/configs")
