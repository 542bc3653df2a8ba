// What TLS costs the server per frame and per FRAME_ACK, from OpenSSL alone (no sockets): the
// server's SSL writing a level-1-sized FRAME (12 KB, one record) into a memory BIO and the bytes
// read out again, as Asio's ssl::stream does with its BIO pair before the socket send; reading
// one FRAME_ACK-sized record; beside the baselines measured in the same run: the plain copy of
// the frame and AES-128/256-GCM over its bytes alone. The difference between SslWriteFrame and
// AesGcm is OpenSSL's per-record cost (framing, its buffers and copies), which a user-space TLS
// stream pays on top of the cipher (docs/serving-over-the-internet.md, "TLS CPU per viewer").
#include <benchmark/benchmark.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace {

constexpr std::size_t kFrameBytes = 12 * 1024;
constexpr std::size_t kAckBytes = 24;

// A P-256 key and a self-signed certificate for it, made in memory.
struct Identity {
  EVP_PKEY* key = nullptr;
  X509* cert = nullptr;
  Identity() {
    key = EVP_EC_gen("P-256");
    cert = X509_new();
    ASN1_INTEGER_set(X509_get_serialNumber(cert), 1);
    X509_gmtime_adj(X509_getm_notBefore(cert), 0);
    X509_gmtime_adj(X509_getm_notAfter(cert), 3600);
    X509_set_pubkey(cert, key);
    X509_NAME* name = X509_get_subject_name(cert);
    X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_ASC,
                               reinterpret_cast<const unsigned char*>("bench"), -1, -1, 0);
    X509_set_issuer_name(cert, name);
    X509_sign(cert, key, EVP_sha256());
  }
  ~Identity() {
    X509_free(cert);
    EVP_PKEY_free(key);
  }
};

// A server and a client SSL joined by two memory BIOs, handshake done.
struct Pair {
  SSL_CTX* server_ctx = SSL_CTX_new(TLS_server_method());
  SSL_CTX* client_ctx = SSL_CTX_new(TLS_client_method());
  SSL* server = nullptr;
  SSL* client = nullptr;
  BIO* to_client = BIO_new(BIO_s_mem());  // the server's output
  BIO* to_server = BIO_new(BIO_s_mem());

  explicit Pair(const Identity& id, const char* ciphersuite) {
    SSL_CTX_use_certificate(server_ctx, id.cert);
    SSL_CTX_use_PrivateKey(server_ctx, id.key);
    SSL_CTX_set_min_proto_version(server_ctx, TLS1_3_VERSION);
    SSL_CTX_set_ciphersuites(server_ctx, ciphersuite);
    SSL_CTX_set_ciphersuites(client_ctx, ciphersuite);
    SSL_CTX_set_num_tickets(server_ctx, 0);
    server = SSL_new(server_ctx);
    client = SSL_new(client_ctx);
    BIO_up_ref(to_client);
    BIO_up_ref(to_server);
    SSL_set_bio(server, to_server, to_client);
    SSL_set_bio(client, to_client, to_server);
    SSL_set_accept_state(server);
    SSL_set_connect_state(client);
    for (int i = 0; i < 10 && (!SSL_is_init_finished(server) || !SSL_is_init_finished(client));
         ++i) {
      SSL_do_handshake(client);
      SSL_do_handshake(server);
    }
    if (!SSL_is_init_finished(server) || !SSL_is_init_finished(client)) std::abort();
    ERR_clear_error();
  }
  ~Pair() {
    SSL_free(server);
    SSL_free(client);
    SSL_CTX_free(server_ctx);
    SSL_CTX_free(client_ctx);
  }
};

const Identity& TheIdentity() {
  static const Identity id;
  return id;
}

void BM_CopyFrame(benchmark::State& state) {
  std::vector<unsigned char> frame(kFrameBytes, 7), out(kFrameBytes);
  for (auto _ : state) {
    std::memcpy(out.data(), frame.data(), frame.size());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * kFrameBytes));
}
BENCHMARK(BM_CopyFrame);

void AesGcm(benchmark::State& state, const EVP_CIPHER* cipher) {
  std::vector<unsigned char> frame(kFrameBytes, 7), out(kFrameBytes + 16);
  unsigned char key[32] = {1}, iv[12] = {2}, tag[16];
  EVP_CIPHER_CTX* ctx = EVP_CIPHER_CTX_new();
  EVP_EncryptInit_ex(ctx, cipher, nullptr, key, iv);
  for (auto _ : state) {
    int n = 0;
    EVP_EncryptInit_ex(ctx, nullptr, nullptr, nullptr, iv);
    EVP_EncryptUpdate(ctx, out.data(), &n, frame.data(), static_cast<int>(frame.size()));
    EVP_EncryptFinal_ex(ctx, out.data() + n, &n);
    EVP_CIPHER_CTX_ctrl(ctx, EVP_CTRL_GCM_GET_TAG, 16, tag);
    benchmark::DoNotOptimize(tag);
  }
  EVP_CIPHER_CTX_free(ctx);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * kFrameBytes));
}
void BM_AesGcm128(benchmark::State& state) { AesGcm(state, EVP_aes_128_gcm()); }
void BM_AesGcm256(benchmark::State& state) { AesGcm(state, EVP_aes_256_gcm()); }
BENCHMARK(BM_AesGcm128);
BENCHMARK(BM_AesGcm256);

// SSL_write of one frame, then its record read out of the BIO (what Asio sends).
void SslWriteFrame(benchmark::State& state, const char* suite) {
  Pair pair(TheIdentity(), suite);
  std::vector<unsigned char> frame(kFrameBytes, 7), out(kFrameBytes + 1024);
  for (auto _ : state) {
    if (SSL_write(pair.server, frame.data(), static_cast<int>(frame.size())) <= 0) std::abort();
    while (BIO_read(pair.to_client, out.data(), static_cast<int>(out.size())) > 0) {
    }
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * kFrameBytes));
}
void BM_SslWriteFrameAes128(benchmark::State& state) {
  SslWriteFrame(state, "TLS_AES_128_GCM_SHA256");
}
void BM_SslWriteFrameAes256(benchmark::State& state) {
  SslWriteFrame(state, "TLS_AES_256_GCM_SHA384");
}
BENCHMARK(BM_SslWriteFrameAes128);
BENCHMARK(BM_SslWriteFrameAes256);

// One FRAME_ACK-sized record from the client, read by the server (and the SSL_read after it that
// finds no more, as a stream's next read does).
void BM_SslReadAck(benchmark::State& state) {
  Pair pair(TheIdentity(), "TLS_AES_256_GCM_SHA384");
  std::vector<unsigned char> ack(kAckBytes, 3), in(4096), record(256);
  // One encrypted ack, replayed into the server's BIO each iteration would fail the AEAD
  // sequence check, so the client encrypts a fresh one each time (its cost is subtracted by
  // BM_SslWriteAck below).
  for (auto _ : state) {
    SSL_write(pair.client, ack.data(), static_cast<int>(ack.size()));
    if (SSL_read(pair.server, in.data(), static_cast<int>(in.size())) <= 0) std::abort();
    benchmark::DoNotOptimize(SSL_read(pair.server, in.data(), static_cast<int>(in.size())));
  }
  ERR_clear_error();
}
BENCHMARK(BM_SslReadAck);

void BM_SslWriteAck(benchmark::State& state) {
  Pair pair(TheIdentity(), "TLS_AES_256_GCM_SHA384");
  std::vector<unsigned char> ack(kAckBytes, 3), out(4096);
  for (auto _ : state) {
    SSL_write(pair.client, ack.data(), static_cast<int>(ack.size()));
    while (BIO_read(pair.to_server, out.data(), static_cast<int>(out.size())) > 0) {
    }
  }
}
BENCHMARK(BM_SslWriteAck);

}  // namespace

BENCHMARK_MAIN();
