# Cluster: the compute and edge roles over NATS (issue 6). nats_bus.cpp is the one file that
# includes the NATS C client (Debian libnats-dev). Found through pkg-config: Debian's
# cnats-config.cmake names a static library the package does not ship, so find_package fails.
find_package(PkgConfig REQUIRED)
pkg_check_modules(NATS REQUIRED IMPORTED_TARGET libnats)
handcast_module(cluster
  SOURCES nats_bus.cpp subjects.cpp compute_node.cpp edge_hub.cpp
  DEPS handcast_stream
  PRIVATE_DEPS PkgConfig::NATS spdlog::spdlog nlohmann_json::nlohmann_json)
