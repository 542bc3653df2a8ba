add_library(handcast_core STATIC status.cpp file_io.cpp)
target_include_directories(handcast_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(handcast_core PRIVATE handcast_warnings)
