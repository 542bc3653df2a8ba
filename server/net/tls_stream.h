// The server's TLS byte stream under every TLS session (both ports): OpenSSL driven on the
// connection's own socket, a Beast AsyncStream like beast::ssl_stream, in its place.
//
// Why not Asio's ssl::stream: it feeds OpenSSL through a memory BIO pair and copies every record
// through three buffers of its own per connection (a 16 KB flat_stream coalescing buffer, the BIO
// pair's and its 17 KB output buffer) before the socket; with hundreds of viewers each frame
// goes through hundreds of cold buffers (docs/serving-over-the-internet.md, "Measured"). Here
// a write is encrypted from the caller's buffer (the shared frame, or a thread's scratch when a
// gather write must be coalesced into one record) into OpenSSL's record buffer and sent from
// there with one send() (a BIO of our own on the socket). Reads come through a memory BIO fed by
// the Beast tcp_stream's async_read_some, so the tcp_stream's timeouts (handshake, HTTP) hold.
//
// Security settings are the context's (server/net/tls_context.*): this stream only moves bytes.
// Threading: as any Asio stream, one read and one write at a time, never concurrently with
// each other from two threads (every session runs on its strand; the composed operations'
// intermediate steps run on the final handler's executor).
#pragma once

#include <openssl/ssl.h>

#include <boost/asio/async_result.hpp>
#include <boost/asio/buffer.hpp>
#include <boost/asio/compose.hpp>
#include <boost/asio/ssl/context.hpp>
#include <boost/asio/ssl/error.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/websocket/teardown.hpp>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>

namespace handcast {

class TlsSocketStream {
 public:
  using next_layer_type = boost::beast::tcp_stream;
  using executor_type = next_layer_type::executor_type;

  // The server's side of a TLS connection on `next` (a connected socket), with `context`'s
  // certificate and settings.
  TlsSocketStream(next_layer_type&& next, boost::asio::ssl::context& context);
  TlsSocketStream(TlsSocketStream&&) noexcept;
  TlsSocketStream& operator=(TlsSocketStream&&) = delete;
  ~TlsSocketStream();

  executor_type get_executor() { return next_.get_executor(); }
  next_layer_type& next_layer() { return next_; }
  const next_layer_type& next_layer() const { return next_; }
  SSL* native_handle();

  // The server's handshake. `already_read`: the bytes read off the socket before (Beast's
  // async_detect_ssl), handed to OpenSSL first. Completes with (error_code, bytes of
  // already_read used): all of them.
  template <class Token>
  auto async_handshake(boost::asio::const_buffer already_read, Token&& token) {
    return boost::asio::async_compose<Token, void(boost::system::error_code, std::size_t)>(
        Op<HandshakeStep>{*this, HandshakeStep{already_read}}, token, next_);
  }

  template <class MutableBuffers, class Token>
  auto async_read_some(const MutableBuffers& buffers, Token&& token) {
    boost::asio::mutable_buffer first;
    for (auto it = boost::asio::buffer_sequence_begin(buffers);
         it != boost::asio::buffer_sequence_end(buffers); ++it) {
      if (boost::asio::mutable_buffer b(*it); b.size() > 0) {
        first = b;
        break;
      }
    }
    return boost::asio::async_compose<Token, void(boost::system::error_code, std::size_t)>(
        Op<ReadStep>{*this, ReadStep{first}}, token, next_);
  }

  // Writes the first non-empty buffer whole when it is the only one; else coalesces up to one
  // record (16 KB) of the sequence into the thread's scratch buffer and writes that (one
  // record, one send()). Completes with the bytes written.
  template <class ConstBuffers, class Token>
  auto async_write_some(const ConstBuffers& buffers, Token&& token) {
    return boost::asio::async_compose<Token, void(boost::system::error_code, std::size_t)>(
        Op<WriteStep<ConstBuffers>>{*this, WriteStep<ConstBuffers>{buffers}}, token, next_);
  }

  // close_notify to the peer, if the socket takes it now (never waits).
  void SendCloseNotify();

 private:
  // What an attempt at an OpenSSL call needs next.
  enum class Need { kNothing, kRead, kWrite };
  struct Result {
    Need need = Need::kNothing;
    boost::system::error_code ec;
    std::size_t bytes = 0;
  };
  struct State;

  Result Handshake();
  Result Read(void* data, std::size_t size);
  Result Write(const void* data, std::size_t size);
  std::span<std::uint8_t> InputSpace();
  // Hands `n` bytes read into InputSpace() to OpenSSL; a read that failed (`ec`, eof included)
  // is returned as the error the operation completes with.
  boost::system::error_code Received(const boost::system::error_code& ec, std::size_t n);
  static std::span<std::uint8_t> Scratch(std::size_t size);

  struct HandshakeStep {
    boost::asio::const_buffer already_read;
    bool fed = false;
    Result operator()(TlsSocketStream& s) {
      if (!fed) {
        fed = true;
        s.Feed(already_read);
      }
      Result r = s.Handshake();
      if (r.need == Need::kNothing && !r.ec) r.bytes = already_read.size();
      return r;
    }
  };
  struct ReadStep {
    boost::asio::mutable_buffer into;
    Result operator()(TlsSocketStream& s) {
      if (into.size() == 0) return {};
      return s.Read(into.data(), into.size());
    }
  };
  template <class ConstBuffers>
  struct WriteStep {
    ConstBuffers buffers;
    Result operator()(TlsSocketStream& s) {
      constexpr std::size_t kRecord = 16 * 1024;
      std::size_t nonempty = 0, total = 0;
      boost::asio::const_buffer only;
      for (auto it = boost::asio::buffer_sequence_begin(buffers);
           it != boost::asio::buffer_sequence_end(buffers); ++it) {
        const boost::asio::const_buffer b(*it);
        if (b.size() == 0) continue;
        if (nonempty++ == 0) only = b;
        total += b.size();
      }
      if (total == 0) return {};
      if (nonempty == 1) return s.Write(only.data(), only.size());
      // The same bytes on every retry (OpenSSL wants the write repeated as it was).
      const std::size_t n = std::min(total, kRecord);
      const std::span<std::uint8_t> scratch = Scratch(n);
      boost::asio::buffer_copy(boost::asio::buffer(scratch.data(), n), buffers);
      return s.Write(scratch.data(), n);
    }
  };

  // The one composed operation: try the step; when OpenSSL needs bytes, read some off the socket
  // (through the tcp_stream: its timeouts) and try again; when the socket is full, wait until
  // it takes more and try again.
  template <class Step>
  struct Op {
    TlsSocketStream& stream;
    Step step;
    bool reading = false;

    template <class Self>
    void operator()(Self& self, boost::system::error_code ec = {}, std::size_t n = 0) {
      if (reading) {
        reading = false;
        if (ec = stream.Received(ec, n); ec) return self.complete(ec, 0);
      } else if (ec) {
        return self.complete(ec, 0);
      }
      const Result r = step(stream);
      switch (r.need) {
        case Need::kNothing:
          return self.complete(r.ec, r.bytes);
        case Need::kRead: {
          reading = true;
          const auto space = stream.InputSpace();
          stream.next_.async_read_some(boost::asio::buffer(space.data(), space.size()),
                                       std::move(self));
          return;
        }
        case Need::kWrite:
          stream.next_.socket().async_wait(
              boost::asio::socket_base::wait_write,
              [self = std::move(self)](boost::system::error_code e) mutable { self(e, 0); });
          return;
      }
    }
  };

  void Feed(boost::asio::const_buffer bytes);

  next_layer_type next_;
  std::unique_ptr<State> state_;
};

// What Beast's websocket::stream calls to end the connection under it: close_notify, then the
// TCP stream's own teardown (shutdown of the sending side, reading to the end, close).
void teardown(boost::beast::role_type role, TlsSocketStream& stream, boost::system::error_code& ec);

template <class Handler>
void async_teardown(boost::beast::role_type role, TlsSocketStream& stream, Handler&& handler) {
  stream.SendCloseNotify();
  using boost::beast::websocket::async_teardown;
  async_teardown(role, stream.next_layer(), std::forward<Handler>(handler));
}

}  // namespace handcast
