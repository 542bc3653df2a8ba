# The edge role: viewers served by the protocol session (session/), fed from NATS (cluster/).
# Links no geometry: an edge never runs the frame pipeline.
handcast_module(edge
  SOURCES edge_hub.cpp
  DEPS handcast_session handcast_cluster
  PRIVATE_DEPS spdlog::spdlog nlohmann_json::nlohmann_json)
