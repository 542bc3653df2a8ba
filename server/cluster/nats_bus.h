// The seam to NATS (Debian libnats-dev, the NATS C client): this header and nats_bus.cpp are the
// only code that knows it. A NatsBus is one client connection to a NATS cluster: it connects to
// any of the given servers (retrying in the background while none answers, so start-up order
// does not matter), reconnects to another one when its server goes away (subscriptions are
// restored by the client), and counts what the cluster roles report on /metrics.
//
// Threading: Publish and Subscribe may be called from any thread. Handlers run on the client's
// delivery threads (one per subscription) and must not block for long: a subscription that falls
// more than `pending_messages` behind has messages dropped by the client (a NATS slow consumer:
// counted, reported, never blocking the others).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/metrics.h"
#include "core/status.h"

struct __natsConnection;
struct __natsOptions;
struct __natsSubscription;
struct __natsMsg;

namespace handcast {

struct NatsCallbacks;

struct NatsOptions {
  // nats://host:port or tls://host:port, with the credentials in the URL if the server wants
  // them (nats://user:password@host:port, nats://token@host:port).
  std::vector<std::string> servers;
  std::string creds_file;  // a NATS .creds file (user JWT and NKey seed): --nats-creds
  std::string ca_file;     // PEM: the servers' CA; TLS to every server (--nats-ca)
  std::string name;        // shown in the NATS server's connection list
  std::chrono::milliseconds reconnect_wait{100};
  std::chrono::milliseconds ping_interval{1000};  // a silent server is noticed after 2 of these
  // Per subscription, what may wait for the handler before the client drops (slow consumer).
  int pending_messages = 2048;
  int pending_bytes = 64 << 20;
};

// Parses "nats://a:4222,nats://b:4223" (a bare host:port gets nats://; tls:// and
// credentials in the URL, nats://user:password@host:port, are kept).
StatusOr<std::vector<std::string>> ParseNatsServers(std::string_view list);
// The URL with its credentials hidden (nats://***@host:port), for logs, errors and /metrics.
std::string RedactNatsUrl(std::string_view url);

struct NatsStats {
  bool connected = false;
  std::string server;  // the URL connected to ("" while not)
  std::uint64_t messages_in = 0, bytes_in = 0, messages_out = 0, bytes_out = 0;
  std::uint64_t reconnects = 0, disconnects = 0;
  std::uint64_t slow_consumer_events = 0;  // the client's async errors for a subscription behind
  std::uint64_t dropped = 0;               // messages the client dropped for slow subscriptions
  std::uint64_t publish_errors = 0;
};

// The figures as Prometheus text (handcast_nats_*), for a node's /metrics.
void WriteNatsMetrics(const NatsStats& n, MetricsWriter& out);

// One inbound message, valid during the handler only.
class NatsMessage {
 public:
  std::string_view subject() const;
  std::string_view reply() const;
  std::span<const std::uint8_t> data() const;
  // "" when absent.
  std::string_view header(const char* key) const;

 private:
  friend class NatsBus;
  friend struct NatsCallbacks;
  explicit NatsMessage(__natsMsg* m) : m_(m) {}
  __natsMsg* m_;
};

using NatsHandler = std::function<void(const NatsMessage&)>;
using NatsHeaders = std::vector<std::pair<std::string, std::string>>;

class NatsBus {
 public:
  // Fails only on bad options; an unreachable cluster is retried in the background.
  static StatusOr<std::unique_ptr<NatsBus>> Connect(const NatsOptions& options);
  ~NatsBus();
  NatsBus(const NatsBus&) = delete;
  NatsBus& operator=(const NatsBus&) = delete;

  // Unsubscribes when destroyed; the handler is not called after that returns.
  class Subscription {
   public:
    ~Subscription();
    Subscription(const Subscription&) = delete;
    Subscription& operator=(const Subscription&) = delete;
    std::uint64_t dropped() const;

   private:
    friend class NatsBus;
    friend struct NatsCallbacks;
    struct Closure;
    Subscription(NatsBus* bus, __natsSubscription* sub, std::shared_ptr<Closure> closure)
        : bus_(bus), sub_(sub), closure_(std::move(closure)) {}
    NatsBus* bus_;
    __natsSubscription* sub_;
    std::shared_ptr<Closure> closure_;
  };

  StatusOr<std::unique_ptr<Subscription>> Subscribe(const std::string& subject,
                                                    NatsHandler handler);
  // Buffered while disconnected (up to the client's reconnect buffer); errors are counted.
  Status Publish(const std::string& subject, std::span<const std::uint8_t> data,
                 const NatsHeaders& headers = {}, const std::string& reply = "");
  // Waits until the server acknowledged what was published (or `timeout`).
  Status Flush(std::chrono::milliseconds timeout);
  // A fresh subject prefix for replies to this connection ("_INBOX.<unique>").
  std::string NewInboxPrefix();

  NatsStats Stats() const;
  bool connected() const { return connected_.load(std::memory_order_acquire); }
  // Called (on a client thread) when the connection comes up or goes down.
  void OnConnectionChange(std::function<void(bool connected)> callback);

 private:
  NatsBus() = default;
  friend struct NatsCallbacks;
  void SetConnected(bool up);

  __natsOptions* options_ = nullptr;
  __natsConnection* connection_ = nullptr;
  std::atomic<bool> connected_{false}, closing_{false};
  std::atomic<std::uint64_t> disconnects_{0}, slow_consumer_events_{0}, publish_errors_{0},
      dropped_gone_{0};
  mutable std::mutex mu_;
  std::vector<Subscription*> live_;  // for the dropped count
  std::function<void(bool)> on_change_;
  int pending_messages_ = 2048, pending_bytes_ = 64 << 20;
};

}  // namespace handcast
