# The network: HTTP + WebSocket (Boost.Beast) and raw TCP, either in TLS (OpenSSL on the
# socket, tls_stream.h; contexts from Boost.Asio's ssl::context) or plain; bounded
# per-connection queues.
# Knows bytes and messages, never geometry.
handcast_module(net
  SOURCES outbound_queue.cpp tls_context.cpp tls_stream.cpp net_server.cpp
  DEPS handcast_core Threads::Threads OpenSSL::SSL
  PRIVATE_DEPS spdlog::spdlog)
target_compile_definitions(handcast_net PRIVATE BOOST_ASIO_NO_DEPRECATED)
