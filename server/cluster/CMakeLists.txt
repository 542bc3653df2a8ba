# Cluster: the compute and edge roles over NATS (issue 6). nats_bus.cpp is the one file that
# includes the NATS C client (PkgConfig::NATS, found in cmake/HandcastDependencies.cmake).
handcast_module(cluster
  SOURCES nats_bus.cpp subjects.cpp compute_node.cpp edge_hub.cpp
  DEPS handcast_stream
  PRIVATE_DEPS PkgConfig::NATS spdlog::spdlog nlohmann_json::nlohmann_json)
