# One library per module, in the order the data flows. A module links only what is upstream of
# it: geometry (mesh -> rig -> pose -> weights -> skin -> subdiv -> wrinkle) knows nothing of the
# network.

function(handcast_module name)
  cmake_parse_arguments(M "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(handcast_${name} STATIC ${M_SOURCES})
  target_include_directories(handcast_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_link_libraries(handcast_${name} PUBLIC ${M_DEPS} PRIVATE handcast_warnings ${M_PRIVATE_DEPS})
endfunction()

add_subdirectory(core)
add_subdirectory(mesh)
add_subdirectory(rig)
add_subdirectory(pose)
add_subdirectory(weights)
add_subdirectory(skin)
set(HANDCAST_EXCLUDE_MODULES "" CACHE STRING "Modules to leave out of this build tree (development)")
foreach(later subdiv wrinkle deform source codec protocol net stream cluster)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${later}/CMakeLists.txt AND NOT later IN_LIST HANDCAST_EXCLUDE_MODULES)
    add_subdirectory(${later})
  endif()
endforeach()
add_subdirectory(tools)
if(TARGET handcast_stream AND TARGET handcast_cluster)
  add_subdirectory(app)
endif()
