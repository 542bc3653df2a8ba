handcast_module(weights
  SOURCES bone_heat.cpp cotangent_laplacian.cpp bone_visibility.cpp weight_cache.cpp
  DEPS handcast_rig
  PRIVATE_DEPS Eigen3::Eigen embree spdlog::spdlog)
target_compile_options(handcast_weights PRIVATE -O3)
