# The Blender exporter, tested headless as a user runs it (tests/blender/test_exporter.py).
# Its output, ${CMAKE_CURRENT_BINARY_DIR}/exported.json, is the fixture "blender_curves": a
# C++ test that loads it with the wrinkle-curve loader declares FIXTURES_REQUIRED
# blender_curves. Without Blender the test reports itself skipped (exit status 77), as it does
# when the WebXR hand asset (node_modules) is missing; with HANDCAST_REQUIRE_ASSETS=1 in the
# environment (scripts/test.sh) either fails instead.
find_program(HANDCAST_BLENDER_EXECUTABLE blender DOC "Blender, for the exporter tests")

if(HANDCAST_BLENDER_EXECUTABLE)
  add_test(NAME blender_exporter
    COMMAND ${HANDCAST_BLENDER_EXECUTABLE} -b --factory-startup
            --python ${CMAKE_CURRENT_SOURCE_DIR}/test_exporter.py
            -- --out ${CMAKE_CURRENT_BINARY_DIR}/exported.json)
else()
  handcast_unavailable_test(blender_exporter "blender is not installed (scripts/setup.sh --tests installs it)")
endif()
set_tests_properties(blender_exporter PROPERTIES
  LABELS blender
  SKIP_RETURN_CODE 77
  FIXTURES_SETUP blender_curves
  TIMEOUT 300)

add_executable(test_blender_export exported_curves_test.cpp)
target_link_libraries(test_blender_export PRIVATE handcast_wrinkle handcast_subdiv handcast_rig
                      GTest::gtest_main handcast_warnings)
target_include_directories(test_blender_export PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_blender_export PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  HANDCAST_BLENDER_EXPORTED="${CMAKE_CURRENT_BINARY_DIR}/exported.json")
add_test(NAME blender_export_loads COMMAND test_blender_export)
set_tests_properties(blender_export_loads PROPERTIES LABELS blender FIXTURES_REQUIRED blender_curves)

# Rigs as users bring them (tests/blender/make_rigs.py: Mixamo names in centimetres as COLLADA
# and FBX, Rigify names as GLB), made from the WebXR hand at test time into
# ${CMAKE_CURRENT_BINARY_DIR}/rigs (the fixture "blender_rigs"); imported with handcast-rig
# import and deformed with handcast-deform against configs/rigs/webxr-right.json; the Mixamo FBX
# and the WebXR hand also through scripts/import-rig.sh (wrinkle curves placed in Blender).
if(HANDCAST_BLENDER_EXECUTABLE)
  add_test(NAME blender_make_rigs
    COMMAND ${HANDCAST_BLENDER_EXECUTABLE} -b --factory-startup
            --python ${CMAKE_CURRENT_SOURCE_DIR}/make_rigs.py
            -- --out ${CMAKE_CURRENT_BINARY_DIR}/rigs)
else()
  handcast_unavailable_test(blender_make_rigs "blender is not installed (scripts/setup.sh --tests installs it)")
endif()
set_tests_properties(blender_make_rigs PROPERTIES
  LABELS blender
  SKIP_RETURN_CODE 77
  FIXTURES_SETUP blender_rigs
  TIMEOUT 120)

add_executable(test_blender_rigs imported_rigs_test.cpp)
target_link_libraries(test_blender_rigs PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json
                      glm::glm handcast_warnings)
target_include_directories(test_blender_rigs PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(test_blender_rigs PRIVATE
  HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}"
  HANDCAST_BLENDER_RIGS_DIR="${CMAKE_CURRENT_BINARY_DIR}/rigs"
  HANDCAST_BLENDER="${HANDCAST_BLENDER_EXECUTABLE}"
  HANDCAST_RIG_BIN="$<TARGET_FILE:handcast-rig>"
  HANDCAST_DEFORM_BIN="$<TARGET_FILE:handcast-deform>")
add_dependencies(test_blender_rigs handcast-rig handcast-deform)
add_test(NAME blender_imported_rigs COMMAND test_blender_rigs)
set_tests_properties(blender_imported_rigs PROPERTIES
  LABELS blender FIXTURES_REQUIRED blender_rigs TIMEOUT 120)
