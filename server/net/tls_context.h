// TLS on the listening side (both ports): one OpenSSL server context made from a certificate
// chain and its private key (PEM files), TLS 1.2 or later only. Each connection holds the
// context it was accepted with, so a new context (SIGHUP: NetServer::ReloadTls) serves the
// connections accepted after it while the older ones go on undisturbed.
#pragma once

#include <memory>
#include <string>

#include "core/status.h"

// Declared only: net_server.h includes this header, and its includers need no OpenSSL.
namespace boost::asio::ssl {
class context;
}  // namespace boost::asio::ssl

namespace handcast {

struct TlsFiles {
  std::string cert_file;  // PEM: the server's certificate, then any intermediates
  std::string key_file;   // PEM: its private key (unencrypted)
  bool enabled() const { return !cert_file.empty(); }
};

// Reads and checks both files (the key must match the certificate). The error names the file
// and what OpenSSL said. A certificate already expired or not yet valid is refused too: a
// server that starts with one serves every client an error.
StatusOr<std::shared_ptr<boost::asio::ssl::context>> MakeServerTlsContext(const TlsFiles& files);

// The certificate's subject and expiry, for the log line at start and reload.
std::string DescribeServerCertificate(boost::asio::ssl::context& context);

}  // namespace handcast
