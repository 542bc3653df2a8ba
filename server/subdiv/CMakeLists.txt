# Loop subdivision over OpenSubdiv stencil tables. The only module that sees OpenSubdiv: it is a
# PRIVATE dependency, so its headers never reach the modules downstream.
handcast_module(subdiv
  SOURCES loop_subdivider.cpp
  DEPS handcast_mesh
  PRIVATE_DEPS handcast_opensubdiv)
target_compile_options(handcast_subdiv PRIVATE -O3)
