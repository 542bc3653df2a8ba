# Streams: the one module that ties geometry (deform, codec) to the network (net, protocol).
# Stream::Tick is the frame pipeline; Hub owns the streams and is the session's backend.
handcast_module(stream
  SOURCES sample_source.cpp stream.cpp hub.cpp
  DEPS handcast_deform handcast_codec handcast_source handcast_session
  PRIVATE_DEPS spdlog::spdlog)
