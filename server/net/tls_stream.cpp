#include "net/tls_stream.h"

#include <openssl/bio.h>
#include <openssl/err.h>
#include <sys/socket.h>

#include <array>
#include <boost/asio/error.hpp>
#include <boost/asio/ssl/error.hpp>
#include <cerrno>
#include <vector>

namespace handcast {

namespace asio = boost::asio;
using boost::system::error_code;

namespace {

// The socket BIO records OpenSSL's send() failures here (its errno), so that a write that fails
// says why (a peer gone: broken pipe, reset) rather than "SSL_ERROR_SYSCALL".
struct SocketBioData {
  int fd = -1;
  int last_errno = 0;
};

// OpenSSL's sending side, on the socket itself: send() without SIGPIPE; "retry" when the
// socket's buffer is full (the caller waits until it is writable and writes again).
int SocketBioWrite(BIO* bio, const char* data, int size) {
  auto* d = static_cast<SocketBioData*>(BIO_get_data(bio));
  BIO_clear_retry_flags(bio);
  for (;;) {
    const ssize_t n = ::send(d->fd, data, static_cast<std::size_t>(size), MSG_NOSIGNAL);
    if (n >= 0) return static_cast<int>(n);
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) {
      BIO_set_retry_write(bio);
    } else {
      d->last_errno = errno;
    }
    return -1;
  }
}

long SocketBioCtrl(BIO*, int cmd, long, void*) {
  return cmd == BIO_CTRL_FLUSH ? 1 : 0;  // send() has nothing buffered to flush
}

int SocketBioCreate(BIO* bio) {
  BIO_set_init(bio, 1);
  return 1;
}

const BIO_METHOD* SocketBioMethod() {
  static BIO_METHOD* method = [] {
    BIO_METHOD* m =
        BIO_meth_new(BIO_get_new_index() | BIO_TYPE_SOURCE_SINK, "handcast socket writer");
    BIO_meth_set_write(m, SocketBioWrite);
    BIO_meth_set_ctrl(m, SocketBioCtrl);
    BIO_meth_set_create(m, SocketBioCreate);
    return m;
  }();
  return method;
}

}  // namespace

struct TlsSocketStream::State {
  SSL* ssl = nullptr;
  BIO* in = nullptr;  // memory BIO: what was read off the socket, for OpenSSL to take
  SocketBioData out;
  std::array<std::uint8_t, 8 * 1024> input{};  // one read off the socket
  ~State() {
    if (ssl) SSL_free(ssl);  // frees both BIOs
  }
};

TlsSocketStream::TlsSocketStream(next_layer_type&& next, asio::ssl::context& context)
    : next_(std::move(next)), state_(std::make_unique<State>()) {
  SSL* ssl = SSL_new(context.native_handle());
  if (!ssl) {
    const error_code ec(static_cast<int>(ERR_get_error()), asio::error::get_ssl_category());
    ERR_clear_error();
    throw boost::system::system_error(ec, "SSL_new");
  }
  state_->ssl = ssl;
  // A retried write may come from another buffer with the same bytes (the scratch); records
  // are written whole or not at all; OpenSSL's buffers are freed between writes (idle
  // connections hold none, and the next connection's write reuses the memory while it is hot).
  SSL_set_mode(ssl, SSL_MODE_ACCEPT_MOVING_WRITE_BUFFER | SSL_MODE_RELEASE_BUFFERS);
  state_->in = BIO_new(BIO_s_mem());
  BIO_set_mem_eof_return(state_->in, -1);  // empty: "retry", never end of file
  BIO* out = BIO_new(SocketBioMethod());
  state_->out.fd = next_.socket().native_handle();
  BIO_set_data(out, &state_->out);
  SSL_set_bio(ssl, state_->in, out);
  SSL_set_accept_state(ssl);
  error_code ignored;
  next_.socket().non_blocking(true, ignored);
}

TlsSocketStream::TlsSocketStream(TlsSocketStream&& other) noexcept = default;

TlsSocketStream::~TlsSocketStream() = default;

SSL* TlsSocketStream::native_handle() { return state_->ssl; }

void TlsSocketStream::Feed(asio::const_buffer bytes) {
  if (bytes.size() > 0) BIO_write(state_->in, bytes.data(), static_cast<int>(bytes.size()));
}

std::span<std::uint8_t> TlsSocketStream::InputSpace() { return state_->input; }

error_code TlsSocketStream::Received(const error_code& ec, std::size_t n) {
  if (ec == asio::error::eof) return asio::ssl::error::stream_truncated;  // no close_notify
  if (ec) return ec;
  Feed(asio::buffer(state_->input.data(), n));
  return {};
}

std::span<std::uint8_t> TlsSocketStream::Scratch(std::size_t size) {
  thread_local std::vector<std::uint8_t> scratch;
  if (scratch.size() < size) scratch.resize(size);
  return {scratch.data(), size};
}

namespace {

// What an OpenSSL call that returned `ret` (≤ 0) means.
template <class Result, class Need>
Result Outcome(SSL* ssl, int ret, SocketBioData& out) {
  Result r;
  switch (SSL_get_error(ssl, ret)) {
    case SSL_ERROR_WANT_READ:
      r.need = Need::kRead;
      break;
    case SSL_ERROR_WANT_WRITE:
      r.need = Need::kWrite;
      break;
    case SSL_ERROR_ZERO_RETURN:  // the peer's close_notify
      r.ec = asio::error::eof;
      break;
    case SSL_ERROR_SYSCALL:
      if (out.last_errno == EPIPE)
        r.ec = asio::error::broken_pipe;
      else if (out.last_errno == ECONNRESET)
        r.ec = asio::error::connection_reset;
      else if (out.last_errno != 0)
        r.ec = error_code(out.last_errno, boost::system::system_category());
      else
        r.ec = asio::ssl::error::stream_truncated;
      break;
    default: {
      const unsigned long e = ERR_get_error();
      r.ec = e != 0 ? error_code(static_cast<int>(e), asio::error::get_ssl_category())
                    : error_code(asio::error::fault);
      break;
    }
  }
  ERR_clear_error();
  return r;
}

}  // namespace

TlsSocketStream::Result TlsSocketStream::Handshake() {
  ERR_clear_error();
  const int ret = SSL_do_handshake(state_->ssl);
  if (ret == 1) return {};
  return Outcome<Result, Need>(state_->ssl, ret, state_->out);
}

TlsSocketStream::Result TlsSocketStream::Read(void* data, std::size_t size) {
  ERR_clear_error();
  std::size_t n = 0;
  const int ret = SSL_read_ex(state_->ssl, data, size, &n);
  if (ret == 1) return {Need::kNothing, {}, n};
  return Outcome<Result, Need>(state_->ssl, ret, state_->out);
}

TlsSocketStream::Result TlsSocketStream::Write(const void* data, std::size_t size) {
  ERR_clear_error();
  std::size_t n = 0;
  const int ret = SSL_write_ex(state_->ssl, data, size, &n);
  if (ret == 1) return {Need::kNothing, {}, n};
  return Outcome<Result, Need>(state_->ssl, ret, state_->out);
}

void TlsSocketStream::SendCloseNotify() {
  if (!state_ || !state_->ssl || !SSL_is_init_finished(state_->ssl)) return;
  ERR_clear_error();
  (void)SSL_shutdown(state_->ssl);
  ERR_clear_error();
}

void teardown(boost::beast::role_type role, TlsSocketStream& stream, error_code& ec) {
  stream.SendCloseNotify();
  using boost::beast::websocket::teardown;
  teardown(role, stream.next_layer(), ec);
}

}  // namespace handcast
