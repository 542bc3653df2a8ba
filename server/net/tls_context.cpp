#include "net/tls_context.h"

#include <openssl/err.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>

#include <boost/asio/ssl/context.hpp>
#include <fstream>

namespace handcast {

namespace ssl = boost::asio::ssl;

namespace {

// OpenSSL's reason for the last failure ("no start line", "key values mismatch").
std::string OpenSslReason(const boost::system::error_code& ec) {
  std::string why = ec.message();
  if (const unsigned long e = ERR_peek_last_error(); e != 0) {
    if (const char* reason = ERR_reason_error_string(e)) why = reason;
  }
  ERR_clear_error();
  return why;
}

Status Readable(const std::string& what, const std::string& path) {
  std::ifstream in(path);
  if (!in) return IoError("tls." + what + ": cannot read '" + path + "'");
  return Status::Ok();
}

}  // namespace

StatusOr<std::shared_ptr<ssl::context>> MakeServerTlsContext(const TlsFiles& files) {
  if (files.cert_file.empty() || files.key_file.empty())
    return InvalidArgument(
        "tls: both a certificate (tls.cert, --tls-cert) and its key "
        "(tls.key, --tls-key) are needed");
  HANDCAST_RETURN_IF_ERROR(Readable("cert", files.cert_file));
  HANDCAST_RETURN_IF_ERROR(Readable("key", files.key_file));
  auto context = std::make_shared<ssl::context>(ssl::context::tls_server);
  SSL_CTX* native = context->native_handle();
  // TLS 1.2 and 1.3 only; OpenSSL's default cipher lists for them (forward secrecy, AEAD first).
  SSL_CTX_set_min_proto_version(native, TLS1_2_VERSION);
  context->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 |
                       ssl::context::no_sslv3 | ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 |
                       ssl::context::single_dh_use);
  SSL_CTX_set_options(native, SSL_OP_NO_RENEGOTIATION | SSL_OP_CIPHER_SERVER_PREFERENCE);
  // No session tickets or cache: a reconnecting viewer pays a full handshake, and a reloaded
  // certificate is never undercut by a resumed session of the old one.
  SSL_CTX_set_session_cache_mode(native, SSL_SESS_CACHE_OFF);
  SSL_CTX_set_num_tickets(native, 0);
  boost::system::error_code ec;
  context->use_certificate_chain_file(files.cert_file, ec);
  if (ec) return InvalidArgument("tls.cert '" + files.cert_file + "': " + OpenSslReason(ec));
  const auto not_its_key = [&] {
    return InvalidArgument("tls.key '" + files.key_file + "' is not the key of the certificate '" +
                           files.cert_file + "'");
  };
  context->use_private_key_file(files.key_file, ssl::context::pem, ec);
  if (ec) {
    const std::string why = OpenSslReason(ec);
    if (why == "key values mismatch") return not_its_key();
    return InvalidArgument("tls.key '" + files.key_file + "': " + why);
  }
  if (SSL_CTX_check_private_key(native) != 1) {
    ERR_clear_error();
    return not_its_key();
  }
  const X509* cert = SSL_CTX_get0_certificate(native);
  if (X509_cmp_current_time(X509_get0_notAfter(cert)) <= 0)
    return InvalidArgument("tls.cert '" + files.cert_file + "' has expired (" +
                           DescribeServerCertificate(*context) + ")");
  if (X509_cmp_current_time(X509_get0_notBefore(cert)) >= 0)
    return InvalidArgument("tls.cert '" + files.cert_file + "' is not valid yet");
  return context;
}

std::string DescribeServerCertificate(ssl::context& context) {
  const X509* cert = SSL_CTX_get0_certificate(context.native_handle());
  if (!cert) return "no certificate";
  std::string out;
  char subject[256] = {};
  X509_NAME_oneline(X509_get_subject_name(cert), subject, sizeof subject);
  out = subject;
  BIO* bio = BIO_new(BIO_s_mem());
  if (bio) {
    ASN1_TIME_print(bio, X509_get0_notAfter(cert));
    char* data = nullptr;
    const long n = BIO_get_mem_data(bio, &data);
    out += ", valid until " + std::string(data, static_cast<std::size_t>(n));
    BIO_free(bio);
  }
  return out;
}

}  // namespace handcast
