# The cluster's seam to NATS, shared by the compute and edge roles: nats_bus.cpp is the one file
# that includes the NATS C client (PkgConfig::NATS, found in cmake/HandcastDependencies.cmake),
# subjects.cpp the one place that spells the subjects. No geometry.
handcast_module(cluster
  SOURCES nats_bus.cpp subjects.cpp cluster_node.cpp
  DEPS handcast_core
  PRIVATE_DEPS PkgConfig::NATS spdlog::spdlog nlohmann_json::nlohmann_json)
