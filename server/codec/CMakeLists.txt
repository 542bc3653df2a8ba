# Frame encoding (keyframes and delta frames) and decoding over Draco and meshoptimizer (the
# meshopt updates, meshopt_update.h). The only module that sees Draco or meshoptimizer: a PRIVATE dependency, so its headers never reach the modules downstream (and they are
# SYSTEM includes, so -Werror does not reach them).
if(NOT TARGET draco::draco_static)
  message(FATAL_ERROR "handcast_codec needs Draco (libdraco-dev)")
endif()

# Debian's Draco is built with its transcoder and carries its own copy of tinygltf, a different
# version from libtinygltf.so, with the same symbol names. Linked as libdraco.so, or as
# libdraco.a ahead of libtinygltf.so, it takes over the rig loader's tinygltf calls and glTF
# loading crashes (free(): invalid size). We link a copy of libdraco.a without its glTF and
# file-I/O members (the codec needs neither), so no link order can pick Draco's tinygltf.
set(HANDCAST_DRACO_ARCHIVE ${CMAKE_CURRENT_BINARY_DIR}/libdraco_codec_only.a)
add_custom_command(
  OUTPUT ${HANDCAST_DRACO_ARCHIVE}
  COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:draco::draco_static> ${HANDCAST_DRACO_ARCHIVE}
  COMMAND ${CMAKE_AR} d ${HANDCAST_DRACO_ARCHIVE} tiny_gltf_utils.cc.o gltf_decoder.cc.o
          gltf_encoder.cc.o gltf_utils.cc.o mesh_io.cc.o scene_io.cc.o
  DEPENDS $<TARGET_FILE:draco::draco_static>
  COMMENT "libdraco.a without its tinygltf (see server/codec/CMakeLists.txt)"
  VERBATIM)
add_custom_target(handcast_draco_archive DEPENDS ${HANDCAST_DRACO_ARCHIVE})
add_library(handcast_draco INTERFACE)
target_include_directories(handcast_draco SYSTEM INTERFACE
                           $<TARGET_PROPERTY:draco::draco_static,INTERFACE_INCLUDE_DIRECTORIES>)
target_link_libraries(handcast_draco INTERFACE ${HANDCAST_DRACO_ARCHIVE})
add_dependencies(handcast_draco handcast_draco_archive)

handcast_module(codec
  SOURCES frame_codec.cpp draco_geometry.cpp meshopt_update.cpp frame_encoder.cpp frame_decoder.cpp
  DEPS handcast_mesh
  PRIVATE_DEPS handcast_draco meshoptimizer::meshoptimizer)
target_compile_options(handcast_codec PRIVATE -O3)
