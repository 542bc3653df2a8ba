# The command-line tools, run as a user runs them: real files in, real files out, and bad
# input checked for its exit status and its one-line message.
add_executable(test_cli_deform deform_cli_test.cpp)
target_link_libraries(test_cli_deform PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json handcast_warnings)
target_include_directories(test_cli_deform PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_cli_deform PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  HANDCAST_DEFORM_BIN="$<TARGET_FILE:handcast-deform>")
add_dependencies(test_cli_deform handcast-deform)
handcast_discover_tests(test_cli_deform LABELS cli)

add_executable(test_cli_convert convert_cli_test.cpp)
target_link_libraries(test_cli_convert PRIVATE GTest::gtest_main handcast_source handcast_warnings)
target_include_directories(test_cli_convert PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_cli_convert PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  HANDCAST_SHARED_DATA_DIR="${HANDCAST_SOURCE_DIR}/../shared/data"
  HANDCAST_CONVERT_BIN="$<TARGET_FILE:handcast-convert>")
add_dependencies(test_cli_convert handcast-convert)
handcast_discover_tests(test_cli_convert LABELS cli)

add_executable(test_cli_rig rig_cli_test.cpp)
target_link_libraries(test_cli_rig PRIVATE GTest::gtest_main handcast_rig TinyGLTF::TinyGLTF
                      handcast_warnings)
target_include_directories(test_cli_rig PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_cli_rig PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  TINYGLTF_NO_INCLUDE_STB_IMAGE TINYGLTF_NO_INCLUDE_STB_IMAGE_WRITE
  HANDCAST_RIG_BIN="$<TARGET_FILE:handcast-rig>"
  HANDCAST_DEFORM_BIN="$<TARGET_FILE:handcast-deform>")
add_dependencies(test_cli_rig handcast-rig handcast-deform)
handcast_discover_tests(test_cli_rig LABELS cli)
