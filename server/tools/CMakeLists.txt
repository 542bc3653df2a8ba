add_executable(handcast-deform handcast_deform.cpp)
target_link_libraries(handcast-deform PRIVATE handcast_deform
                      CLI11::CLI11 spdlog::spdlog handcast_warnings)

add_executable(handcast-convert handcast_convert.cpp)
target_link_libraries(handcast-convert PRIVATE handcast_source CLI11::CLI11 handcast_warnings)
target_compile_definitions(handcast-convert PRIVATE HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}")

add_executable(handcast-rig handcast_rig.cpp)
target_link_libraries(handcast-rig PRIVATE handcast_rig CLI11::CLI11 nlohmann_json::nlohmann_json
                      spdlog::spdlog handcast_warnings)
