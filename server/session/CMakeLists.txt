#The protocol session both the single server(stream / hub) and an edge node(edge /) serve : the
#client table, HELLO / WELCOME, PING / PONG and the clock, ERROR, the HTTP routes.No geometry.
handcast_module(session SOURCES session.cpp lod_controller.cpp frame_window.cpp DEPS handcast_net
                    handcast_protocol handcast_core nlohmann_json::nlohmann_json)
