# The network: HTTP + WebSocket (Boost.Beast) and raw TCP, either in TLS (OpenSSL through
# Boost.Asio's ssl streams) or plain; bounded per-connection queues.
# Knows bytes and messages, never geometry.
handcast_module(net
  SOURCES outbound_queue.cpp tls_context.cpp net_server.cpp
  DEPS handcast_core Threads::Threads OpenSSL::SSL
  PRIVATE_DEPS spdlog::spdlog)
target_compile_definitions(handcast_net PRIVATE BOOST_ASIO_NO_DEPRECATED)
