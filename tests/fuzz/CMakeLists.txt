# libFuzzer targets, one per parser of bytes from outside. Built by the `fuzz` preset (clang):
# the libraries get -fsanitize=fuzzer-no-link,address,undefined from the top-level options.
function(handcast_fuzzer name)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE ${ARGN} handcast_warnings)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

handcast_fuzzer(joint_sample handcast_pose)
handcast_fuzzer(rig_json handcast_rig)
handcast_fuzzer(gltf handcast_rig)
handcast_fuzzer(weight_cache handcast_weights)
if(TARGET handcast_wrinkle AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_wrinkle_curves.cpp)
  handcast_fuzzer(wrinkle_curves handcast_wrinkle)
endif()
