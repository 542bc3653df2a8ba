# One library per module, in the order the data flows. A module links only what is upstream of
# it: geometry (mesh -> rig -> pose -> weights -> skin -> subdiv -> wrinkle) knows nothing of the
# network.

function(handcast_module name)
  cmake_parse_arguments(M "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(handcast_${name} STATIC ${M_SOURCES})
  target_include_directories(handcast_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(handcast_${name} PUBLIC ${M_DEPS} PRIVATE handcast_warnings ${M_PRIVATE_DEPS})
endfunction()

# Every module, upstream first; each line is one module and each must be there (a missing one
# fails the configure). A new module gets its line at its place in the flow, and its unit tests
# a tests/unit/<module>/CMakeLists.txt (see tests/CMakeLists.txt). The wire protocol
# (handcast_protocol, which stream links) is protocol/cpp, added from the top level.
add_subdirectory(core)
add_subdirectory(mesh)
add_subdirectory(rig)
add_subdirectory(pose)
add_subdirectory(weights)
add_subdirectory(skin)
add_subdirectory(subdiv)
add_subdirectory(wrinkle)
add_subdirectory(deform)
add_subdirectory(source)
add_subdirectory(codec)
add_subdirectory(net)
add_subdirectory(session)
add_subdirectory(stream)
add_subdirectory(cluster)
add_subdirectory(compute)
add_subdirectory(edge)

# The programs built on the modules.
add_subdirectory(tools)
add_subdirectory(app)
