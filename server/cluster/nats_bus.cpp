#include "cluster/nats_bus.h"

#include <nats/nats.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <fstream>
#include <sstream>

namespace handcast {

namespace {

Status NatsError(const std::string& what, natsStatus s) {
  return IoError(std::string(what) + ": " + natsStatus_GetText(s));
}

// The status, and what the server said when it closed the connection (a wrong password:
// "Authorization Violation"), which the status alone does not tell.
Status NatsError(const std::string& what, natsStatus s, natsConnection* connection) {
  const char* said = nullptr;
  if (connection && natsConnection_GetLastError(connection, &said) != NATS_OK && said && *said &&
      std::string_view(said) != natsStatus_GetText(s))
    return IoError(what + ": " + natsStatus_GetText(s) + " (" + said + ")");
  return NatsError(what, s);
}

}  // namespace

StatusOr<std::vector<std::string>> ParseNatsServers(std::string_view list) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= list.size()) {
    std::size_t end = list.find(',', start);
    if (end == std::string_view::npos) end = list.size();
    std::string item(list.substr(start, end - start));
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (!item.empty()) {
      if (item.find("://") == std::string::npos) item = "nats://" + item;
      const std::string shown = RedactNatsUrl(item);
      if (item.rfind("nats://", 0) != 0 && item.rfind("tls://", 0) != 0)
        return InvalidArgument("--nats: '" + shown + "' is not a nats:// or tls:// URL");
      std::string hostport = item.substr(item.find("://") + 3);
      if (const auto at = hostport.rfind('@'); at != std::string::npos) {
        if (at == 0) return InvalidArgument("--nats: '" + shown + "' has empty credentials");
        hostport = hostport.substr(at + 1);
      }
      const auto colon = hostport.rfind(':');
      if (hostport.empty() || colon == 0 || hostport.find('/') != std::string::npos)
        return InvalidArgument("--nats: '" + shown + "' is not nats://[user:password@]host[:port]");
      if (colon != std::string::npos) {
        const std::string port = hostport.substr(colon + 1);
        if (port.empty() || port.size() > 5 ||
            !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; }) ||
            std::stoi(port) == 0 || std::stoi(port) > 65535)
          return InvalidArgument("--nats: '" + shown + "' has a bad port");
      }
      out.push_back(std::move(item));
    }
    start = end + 1;
  }
  if (out.empty())
    return InvalidArgument("--nats: no server given (nats://host:port[,nats://host:port...])");
  return out;
}

std::string RedactNatsUrl(std::string_view url) {
  const auto scheme = url.find("://");
  const auto start = scheme == std::string_view::npos ? 0 : scheme + 3;
  const auto at = url.rfind('@');
  if (at == std::string_view::npos || at < start) return std::string(url);
  return std::string(url.substr(0, start)) + "***" + std::string(url.substr(at));
}

void WriteNatsMetrics(const NatsStats& n, MetricsWriter& w) {
  w.Single("handcast_nats_connected", MetricType::kGauge,
           "1 while this node is connected to a NATS server.",
           static_cast<std::uint64_t>(n.connected ? 1 : 0));
  if (!n.server.empty()) {
    w.Family("handcast_nats_server", MetricType::kGauge,
             "The NATS server this node is connected to.");
    w.Sample(std::uint64_t{1}, {{"url", n.server}});
  }
  w.Single("handcast_nats_messages_in_total", MetricType::kCounter, "Messages received.",
           n.messages_in);
  w.Single("handcast_nats_messages_out_total", MetricType::kCounter, "Messages published.",
           n.messages_out);
  w.Single("handcast_nats_bytes_in_total", MetricType::kCounter, "Bytes received.", n.bytes_in);
  w.Single("handcast_nats_bytes_out_total", MetricType::kCounter, "Bytes published.", n.bytes_out);
  w.Single("handcast_nats_reconnects_total", MetricType::kCounter, "Reconnections.", n.reconnects);
  w.Single("handcast_nats_disconnects_total", MetricType::kCounter, "Disconnections.",
           n.disconnects);
  w.Single("handcast_nats_slow_consumer_total", MetricType::kCounter,
           "Slow-consumer reports from the NATS client (a subscription fell behind).",
           n.slow_consumer_events);
  w.Single("handcast_nats_dropped_total", MetricType::kCounter,
           "Messages the NATS client dropped for subscriptions that fell behind.", n.dropped);
  w.Single("handcast_nats_publish_errors_total", MetricType::kCounter, "Failed publishes.",
           n.publish_errors);
}

std::string_view NatsMessage::subject() const { return natsMsg_GetSubject(m_); }
std::string_view NatsMessage::reply() const {
  const char* r = natsMsg_GetReply(m_);
  return r ? r : "";
}
std::span<const std::uint8_t> NatsMessage::data() const {
  return {reinterpret_cast<const std::uint8_t*>(natsMsg_GetData(m_)),
          static_cast<std::size_t>(natsMsg_GetDataLength(m_))};
}
std::string_view NatsMessage::header(const char* key) const {
  const char* value = nullptr;
  if (natsMsgHeader_Get(m_, key, &value) != NATS_OK || !value) return "";
  return value;
}

struct NatsBus::Subscription::Closure {
  NatsHandler handler;
  std::mutex mu;  // held while the handler runs; the destructor takes it to wait one out
  bool active = true;
};

struct NatsCallbacks {
  static void Disconnected(natsConnection*, void* self) {
    auto* bus = static_cast<NatsBus*>(self);
    bus->disconnects_.fetch_add(1, std::memory_order_relaxed);
    bus->SetConnected(false);
  }
  static void Closed(natsConnection* connection, void*) {
    const char* said = nullptr;
    if (natsConnection_GetLastError(connection, &said) != NATS_OK && said && *said)
      spdlog::error("nats: connection closed: {}", said);
  }
  static void Connected(natsConnection*, void* self) {
    static_cast<NatsBus*>(self)->SetConnected(true);
  }
  static void Error(natsConnection*, natsSubscription*, natsStatus err, void* self) {
    auto* bus = static_cast<NatsBus*>(self);
    if (err == NATS_SLOW_CONSUMER) {
      // Once per burst from the client; the dropped count says how many.
      if (bus->slow_consumer_events_.fetch_add(1, std::memory_order_relaxed) % 100 == 0)
        spdlog::warn("nats: slow consumer: messages dropped for a subscription that fell behind");
    } else {
      spdlog::warn("nats: {}", natsStatus_GetText(err));
    }
  }
  static void Complete(void* keep) {
    delete static_cast<std::shared_ptr<NatsBus::Subscription::Closure>*>(keep);
  }
  static void Message(natsConnection*, natsSubscription*, natsMsg* msg, void* closure) {
    auto* c = static_cast<NatsBus::Subscription::Closure*>(closure);
    {
      std::lock_guard lock(c->mu);
      if (c->active) {
        try {
          c->handler(NatsMessage(msg));
        } catch (const std::exception& e) {
          spdlog::error("nats: handler for {}: {}", natsMsg_GetSubject(msg), e.what());
        }
      }
    }
    natsMsg_Destroy(msg);
  }
};

StatusOr<std::unique_ptr<NatsBus>> NatsBus::Connect(const NatsOptions& options) {
  if (options.servers.empty()) return InvalidArgument("no NATS server given");
  std::unique_ptr<NatsBus> bus(new NatsBus());
  natsOptions* o = nullptr;
  if (natsStatus s = natsOptions_Create(&o); s != NATS_OK) return NatsError("NATS options", s);
  bus->options_ = o;
  bus->pending_messages_ = options.pending_messages;
  bus->pending_bytes_ = options.pending_bytes;
  std::vector<const char*> urls;
  for (const auto& u : options.servers) urls.push_back(u.c_str());
  natsStatus s = natsOptions_SetServers(o, urls.data(), static_cast<int>(urls.size()));
  if (s == NATS_OK && !options.name.empty()) s = natsOptions_SetName(o, options.name.c_str());
  if (s == NATS_OK) s = natsOptions_SetMaxReconnect(o, -1);  // forever
  if (s == NATS_OK) s = natsOptions_SetReconnectWait(o, options.reconnect_wait.count());
  if (s == NATS_OK) s = natsOptions_SetReconnectJitter(o, 50, 50);
  if (s == NATS_OK) s = natsOptions_SetPingInterval(o, options.ping_interval.count());
  if (s == NATS_OK) s = natsOptions_SetMaxPingsOut(o, 2);
  if (s == NATS_OK) s = natsOptions_SetTimeout(o, 1000);
  if (s == NATS_OK) s = natsOptions_SetReconnectBufSize(o, 32 << 20);
  if (s == NATS_OK) s = natsOptions_SetMaxPendingMsgs(o, options.pending_messages);
  if (s == NATS_OK) s = natsOptions_SetNoEcho(o, false);
  if (s == NATS_OK && !options.creds_file.empty()) {
    if (!std::ifstream(options.creds_file))
      return IoError("--nats-creds: cannot read '" + options.creds_file + "'");
    s = natsOptions_SetUserCredentialsFromFiles(o, options.creds_file.c_str(), nullptr);
    if (s != NATS_OK) return NatsError("--nats-creds '" + options.creds_file + "'", s);
  }
  if (s == NATS_OK && !options.ca_file.empty()) {
    if (!std::ifstream(options.ca_file))
      return IoError("--nats-ca: cannot read '" + options.ca_file + "'");
    s = natsOptions_SetSecure(o, true);
    if (s == NATS_OK) s = natsOptions_LoadCATrustedCertificates(o, options.ca_file.c_str());
    if (s != NATS_OK) return NatsError("--nats-ca '" + options.ca_file + "'", s);
  }
  // Write each publish at once instead of leaving it for the client's flusher thread: a frame
  // is a whole message every 16 ms, and the edge hop's latency is the point (docs/cluster.md).
  if (s == NATS_OK) s = natsOptions_SetSendAsap(o, true);
  if (s == NATS_OK) s = natsOptions_SetDisconnectedCB(o, &NatsCallbacks::Disconnected, bus.get());
  if (s == NATS_OK) s = natsOptions_SetReconnectedCB(o, &NatsCallbacks::Connected, bus.get());
  if (s == NATS_OK) s = natsOptions_SetErrorHandler(o, &NatsCallbacks::Error, bus.get());
  if (s == NATS_OK) s = natsOptions_SetClosedCB(o, &NatsCallbacks::Closed, bus.get());
  if (s != NATS_OK) return NatsError("NATS options", s);
  // Once without retrying: a server that answers and refuses the credentials or the TLS is a
  // configuration error to report now (in the background it would only close the connection);
  // only "no server answers" is worth waiting for.
  s = natsOptions_SetRetryOnFailedConnect(o, false, nullptr, nullptr);
  if (s == NATS_OK) s = natsConnection_Connect(&bus->connection_, o);
  if (s != NATS_OK && s != NATS_NO_SERVER) {
    std::string said = nats_GetLastError(nullptr) ? nats_GetLastError(nullptr) : "";
    if (const auto at = said.find("): "); said.rfind('(', 0) == 0 && at != std::string::npos)
      said = said.substr(at + 3);  // "(conn.c:1905): Authorization Violation"
    return IoError(std::string("NATS connect: ") + natsStatus_GetText(s) +
                   (said.empty() ? "" : ": " + said));
  }
  // No server answering yet: keep trying in the background (the connected callback says when).
  if (s == NATS_NO_SERVER) {
    s = natsOptions_SetRetryOnFailedConnect(o, true, &NatsCallbacks::Connected, bus.get());
    if (s == NATS_OK) s = natsConnection_Connect(&bus->connection_, o);
  }
  if (s == NATS_OK) {
    bus->SetConnected(true);
  } else if (s == NATS_NOT_YET_CONNECTED) {
    spdlog::warn("nats: no server of {} answers yet; retrying in the background",
                 options.servers.size());
  } else {
    return NatsError("NATS connect", s);
  }
  return bus;
}

NatsBus::~NatsBus() {
  closing_.store(true);  // the disconnect that follows is ours, not a fault
  if (connection_) {
    natsConnection_Close(connection_);
    natsConnection_Destroy(connection_);
  }
  if (options_) natsOptions_Destroy(options_);
}

void NatsBus::SetConnected(bool up) {
  const bool was = connected_.exchange(up, std::memory_order_acq_rel);
  if (was == up) return;
  if (up && connection_) {
    char url[256] = {};
    natsConnection_GetConnectedUrl(connection_, url, sizeof url);
    spdlog::info("nats: connected to {}", RedactNatsUrl(url));
  } else if (!up && !closing_.load()) {
    spdlog::warn("nats: disconnected; reconnecting");
  }
  std::function<void(bool)> cb;
  {
    std::lock_guard lock(mu_);
    cb = on_change_;
  }
  if (cb) cb(up);
}

void NatsBus::OnConnectionChange(std::function<void(bool)> callback) {
  std::lock_guard lock(mu_);
  on_change_ = std::move(callback);
}

NatsBus::Subscription::~Subscription() {
  {
    std::lock_guard lock(closure_->mu);  // waits for a handler that is running
    closure_->active = false;
  }
  {
    std::lock_guard lock(bus_->mu_);
    std::erase(bus_->live_, this);
    bus_->dropped_gone_.fetch_add(dropped(), std::memory_order_relaxed);
  }
  natsSubscription_Unsubscribe(sub_);
  natsSubscription_Destroy(sub_);
  // The closure itself is released by the client's completion callback (Subscribe), once no
  // message handler can run any more.
}

std::uint64_t NatsBus::Subscription::dropped() const {
  int64_t n = 0;
  if (natsSubscription_GetDropped(sub_, &n) != NATS_OK) return 0;
  return n > 0 ? static_cast<std::uint64_t>(n) : 0;
}

StatusOr<std::unique_ptr<NatsBus::Subscription>> NatsBus::Subscribe(const std::string& subject,
                                                                    NatsHandler handler) {
  auto closure = std::make_shared<Subscription::Closure>();
  closure->handler = std::move(handler);
  natsSubscription* sub = nullptr;
  natsStatus s = natsConnection_Subscribe(&sub, connection_, subject.c_str(),
                                          &NatsCallbacks::Message, closure.get());
  if (s != NATS_OK) return NatsError("NATS subscribe " + subject, s, connection_);
  natsSubscription_SetPendingLimits(sub, pending_messages_, pending_bytes_);
  auto* keep = new std::shared_ptr<Subscription::Closure>(closure);
  if (natsSubscription_SetOnCompleteCB(sub, &NatsCallbacks::Complete, keep) != NATS_OK)
    delete keep;  // then closure_ holds it
  std::unique_ptr<Subscription> out(new Subscription(this, sub, std::move(closure)));
  std::lock_guard lock(mu_);
  live_.push_back(out.get());
  return out;
}

Status NatsBus::Publish(const std::string& subject, std::span<const std::uint8_t> data,
                        const NatsHeaders& headers, const std::string& reply) {
  natsStatus s = NATS_OK;
  if (headers.empty()) {
    s = reply.empty() ? natsConnection_Publish(connection_, subject.c_str(), data.data(),
                                               static_cast<int>(data.size()))
                      : natsConnection_PublishRequest(connection_, subject.c_str(), reply.c_str(),
                                                      data.data(), static_cast<int>(data.size()));
  } else {
    natsMsg* m = nullptr;
    s = natsMsg_Create(&m, subject.c_str(), reply.empty() ? nullptr : reply.c_str(),
                       reinterpret_cast<const char*>(data.data()), static_cast<int>(data.size()));
    for (const auto& [k, v] : headers)
      if (s == NATS_OK) s = natsMsgHeader_Set(m, k.c_str(), v.c_str());
    if (s == NATS_OK) s = natsConnection_PublishMsg(connection_, m);
    natsMsg_Destroy(m);
  }
  if (s != NATS_OK) {
    publish_errors_.fetch_add(1, std::memory_order_relaxed);
    return NatsError("NATS publish " + subject, s, connection_);
  }
  return Status::Ok();
}

Status NatsBus::Flush(std::chrono::milliseconds timeout) {
  const natsStatus s = natsConnection_FlushTimeout(connection_, timeout.count());
  return s == NATS_OK ? Status::Ok() : NatsError("NATS flush", s);
}

std::string NatsBus::NewInboxPrefix() {
  natsInbox* inbox = nullptr;
  if (natsInbox_Create(&inbox) != NATS_OK) return "_INBOX.handcast";
  std::string out = inbox;
  natsInbox_Destroy(inbox);
  return out;
}

NatsStats NatsBus::Stats() const {
  NatsStats out;
  out.connected = connected();
  natsStatistics* st = nullptr;
  if (natsStatistics_Create(&st) == NATS_OK) {
    if (natsConnection_GetStats(connection_, st) == NATS_OK)
      natsStatistics_GetCounts(st, &out.messages_in, &out.bytes_in, &out.messages_out,
                               &out.bytes_out, &out.reconnects);
    natsStatistics_Destroy(st);
  }
  if (out.connected) {
    char url[256] = {};
    if (natsConnection_GetConnectedUrl(connection_, url, sizeof url) == NATS_OK)
      out.server = RedactNatsUrl(url);
  }
  out.disconnects = disconnects_.load();
  out.slow_consumer_events = slow_consumer_events_.load();
  out.publish_errors = publish_errors_.load();
  std::lock_guard lock(mu_);
  out.dropped = dropped_gone_.load();
  for (const Subscription* s : live_) out.dropped += s->dropped();
  return out;
}

}  // namespace handcast
