add_library(handcast_core STATIC status.cpp file_io.cpp json.cpp metrics.cpp text.cpp)
target_include_directories(handcast_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(handcast_core PUBLIC nlohmann_json::nlohmann_json PRIVATE handcast_warnings)
