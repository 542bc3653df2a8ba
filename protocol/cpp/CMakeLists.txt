# The wire protocol (protocol/PROTOCOL.md): message structs, codec, TCP framing, clock sync.
# Knows nothing of geometry or sockets; depends on handcast_core only (Status).
add_library(handcast_protocol STATIC message.cpp codec.cpp framing.cpp clock_sync.cpp utf8.cpp)
# Included as "protocol/cpp/codec.h", from the repository root.
target_include_directories(handcast_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../..)
target_link_libraries(handcast_protocol PUBLIC handcast_core PRIVATE handcast_warnings)
