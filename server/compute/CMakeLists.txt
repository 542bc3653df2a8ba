#The compute role : a hub's streams (stream/) published on NATS (cluster/) for edge nodes.
handcast_module(compute SOURCES compute_node.cpp DEPS handcast_stream handcast_cluster PRIVATE_DEPS
                    spdlog::spdlog)
