add_executable(handcast-deform handcast_deform.cpp)
target_link_libraries(handcast-deform PRIVATE handcast_deform
                      CLI11::CLI11 spdlog::spdlog handcast_warnings)
