# Wrinkles (Rohmer et al. 2010; Wires, Singh & Fiume 1998): stretch tensor field, circular-arc
# fold model, wrinkle-curve files, curve binding (once per rig and subdivision level) and the
# per-frame wrinkle job. Takes meshes and spans only: nothing of rig/pose/skin/subdiv.
# FLANN lives in kd_tree.cpp alone (its headers #define BLOCK_BYTES, which breaks Beast).
if(NOT TARGET handcast_flann)
  message(FATAL_ERROR "handcast_wrinkle needs FLANN (libflann-dev) and liblz4")
endif()
handcast_module(wrinkle
  SOURCES stretch_field.cpp arc_model.cpp wrinkle_curves.cpp kd_tree.cpp wrinkle_binding.cpp
          wrinkle_job.cpp
  DEPS handcast_mesh nlohmann_json::nlohmann_json
  PRIVATE_DEPS handcast_flann)
# No errno from sqrt/pow and no trapping compares: lets sqrt compile to one instruction and the
# stretch loops vectorise. Nothing here reads errno or floating-point exception flags.
target_compile_options(handcast_wrinkle PRIVATE -O3 -fno-math-errno -fno-trapping-math)
