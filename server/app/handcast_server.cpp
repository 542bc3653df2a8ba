// handcast-server: joint-angle streams in, deformed and wrinkled meshes out.
//
//   handcast-server [--config FILE] [--port P] [--tcp-port P] [flags]
//   handcast-server --role compute|edge --nats nats://host:port[,...] [--node-name N] [flags]
//
// --role all (the default) runs everything in one process, no NATS. A cluster (issue 6,
// docs/cluster.md) runs compute nodes (streams, published on NATS) and edge nodes (viewers,
// fed from NATS); see server/cluster/.
//
// With no config it runs the embedded default: the WebXR right hand replaying the real Leap
// recording from npm leapjs-plugins (finger-tap) in a loop as stream "hand", and the builtin
// finger curling as stream "finger", on 127.0.0.1:8080 (TCP 8081). SIGINT/SIGTERM close every
// client with a close frame and exit 0.
//
// With --tls-cert/--tls-key (or "tls" in the config) both ports speak TLS only; SIGHUP reads the
// certificate and key again without dropping a connection. Listening beyond loopback without
// TLS is refused unless --allow-insecure.
#include <pthread.h>
#include <signal.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>

#include "app/server_config.h"
#include "compute/compute_node.h"
#include "edge/edge_hub.h"

#ifndef HANDCAST_DEFAULT_CONFIGS_DIR
#define HANDCAST_DEFAULT_CONFIGS_DIR "configs"
#endif

int main(int argc, char** argv) {
  using namespace handcast;
  CLI::App app{
      "handcast-server: streams deformed, wrinkled hand meshes to viewers (WebSocket, TCP)"};
  std::string config_path, bind, token, static_root, cache_dir, recordings_dir, log_level = "info",
                                                                                role = "all";
  double publisher_timeout_s = -1.0;
  std::string configs_dir = HANDCAST_DEFAULT_CONFIGS_DIR;
  std::string tls_cert, tls_key;
  bool allow_insecure = false;
  int port = -1, tcp_port = -1, threads = 0;
  app.add_option("--config", config_path,
                 "server config JSON (configs/*.json); default: the embedded demo");
  app.add_option("--port", port, "HTTP/WebSocket port (0: any free port)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--tcp-port", tcp_port, "raw TCP port (0: any free port)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--bind", bind, "address to listen on (default 127.0.0.1)");
  app.add_option("--tls-cert", tls_cert,
                 "PEM certificate chain: both ports then speak TLS only (https/wss, tls://); "
                 "SIGHUP reloads it");
  app.add_option("--tls-key", tls_key, "PEM private key of --tls-cert");
  app.add_flag("--allow-insecure", allow_insecure,
               "listen on a non-loopback address without TLS (e.g. behind a TLS proxy)");
  app.add_option("--token", token,
                 "token publishers and controllers must present (or $HANDCAST_TOKEN)");
  app.add_option("--static-root", static_root, "folder served at / (the web viewer)");
  app.add_option("--cache-dir", cache_dir, "heat-weight cache folder");
  app.add_option("--recordings-dir", recordings_dir,
                 "folder RECORD_CONTROL writes live recordings to (default: off)");
  app.add_option("--publisher-timeout", publisher_timeout_s,
                 "seconds a live stream holds its last pose after its publisher left, then it is "
                 "removed and offered anew (0: forever; default 60)")
      ->check(CLI::Range(0.0, 86400.0));
  app.add_option("--threads", threads, "stream tick threads (0: one per core)")
      ->check(CLI::Range(0, 256));
  app.add_option("--configs-dir", configs_dir,
                 "where the embedded default finds rigs and recordings");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  std::string nats, node_name, cluster_creds, cluster_ca;
  std::vector<std::string> allow_origins;
  app.add_option("--allow-origin", allow_origins,
                 "a browser page origin allowed to open the WebSocket besides this server's own, "
                 "e.g. http://127.0.0.1:8091 "
                 "(repeatable; the other edges of a cluster, for viewers given several addresses)");
  double node_timeout_s = 2.0;
  app.add_option("--role", role,
                 "all: one process, no NATS (default); compute: runs the streams and publishes "
                 "them on NATS; edge: serves viewers from NATS")
      ->check(CLI::IsMember({"all", "compute", "edge"}));
  app.add_option("--nats", nats,
                 "NATS servers for --role compute|edge: nats://host:port[,nats://host:port...]");
  app.add_option("--nats-creds", cluster_creds,
                 "NATS credentials file (.creds: user JWT and NKey seed) for --role compute|edge; "
                 "a user and password go in the URL instead: nats://user:password@host:port");
  app.add_option("--nats-ca", cluster_ca,
                 "PEM CA file of the NATS servers: TLS to them (tls://host:port URLs need it "
                 "unless the system's store trusts their certificates)");
  app.add_option("--node-name", node_name,
                 "this node's name in the cluster (A-Z a-z 0-9 _ -; default: role-pid)");
  app.add_option(
         "--node-timeout", node_timeout_s,
         "seconds without a compute node's announcement before an edge takes its streams for gone")
      ->check(CLI::Range(0.2, 60.0));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  ClusterOptions cluster;
  if (role != "all") {
    if (nats.empty()) {
      std::fprintf(stderr, "handcast-server: --role %s needs --nats nats://host:port[,...]\n",
                   role.c_str());
      return 2;
    }
    auto servers = ParseNatsServers(nats);
    if (!servers.ok()) {
      std::fprintf(stderr, "handcast-server: %s\n", servers.status().message().c_str());
      return 2;
    }
    cluster.nats = std::move(servers).value();
    cluster.nats_creds = cluster_creds;
    cluster.nats_ca = cluster_ca;
    cluster.node = node_name.empty() ? role + "-" + std::to_string(getpid()) : node_name;
    cluster.node_timeout = std::chrono::milliseconds(static_cast<int>(node_timeout_s * 1000));
  } else if (!nats.empty()) {
    std::fprintf(stderr, "handcast-server: --nats needs --role compute or edge\n");
    return 2;
  }
  spdlog::set_default_logger(spdlog::stderr_color_mt("handcast"));
  spdlog::set_pattern("%H:%M:%S.%e %^%l%$ %v");
  spdlog::set_level(spdlog::level::from_str(log_level));

  StatusOr<ServerConfig> loaded = config_path.empty()
                                      ? StatusOr<ServerConfig>(DefaultServerConfig(configs_dir))
                                      : LoadServerConfig(config_path);
  if (!loaded.ok()) {
    std::fprintf(stderr, "handcast-server: %s\n", loaded.status().ToString().c_str());
    return 2;
  }
  ServerConfig config = std::move(loaded).value();
  if (port >= 0) config.net.http_port = static_cast<std::uint16_t>(port);
  if (tcp_port >= 0) config.net.tcp_port = static_cast<std::uint16_t>(tcp_port);
  if (!bind.empty()) config.net.bind_address = bind;
  if (!tls_cert.empty() || !tls_key.empty()) {
    if (tls_cert.empty() || tls_key.empty()) {
      std::fprintf(stderr, "handcast-server: --tls-cert and --tls-key go together\n");
      return 2;
    }
    config.net.tls = {tls_cert, tls_key};
  }
  if (Status exposed = CheckExposure(config.net, allow_insecure); !exposed.ok()) {
    std::fprintf(stderr, "handcast-server: %s\n", exposed.message().c_str());
    return 2;
  }
  config.net.allowed_origins.insert(config.net.allowed_origins.end(), allow_origins.begin(),
                                    allow_origins.end());
  if (const char* env = std::getenv("HANDCAST_TOKEN"); env && token.empty()) token = env;
  if (!token.empty()) config.hub.token = token;
  if (!static_root.empty()) config.net.static_root = static_root;
  if (!cache_dir.empty()) config.cache_dir = cache_dir;
  if (!recordings_dir.empty()) config.hub.recordings_dir = recordings_dir;
  if (publisher_timeout_s >= 0.0) config.hub.publisher_timeout_s = publisher_timeout_s;
  if (threads > 0) config.hub.tick_threads = threads;

  // Signals go to this thread only (sigwait below), never to the network or tick threads.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  const std::string host =
      config.net.bind_address == "0.0.0.0" ? "127.0.0.1" : config.net.bind_address;
  auto print_urls = [&](const NetServer& server) {
    const bool tls = server.tls();
    std::printf(
        "handcast-server: viewer at %s://%s:%u/  (WebSocket %s://%s:%u/ws, TCP %s://%s:%u)\n",
        tls ? "https" : "http", host.c_str(), server.http_port(), tls ? "wss" : "ws", host.c_str(),
        server.http_port(), tls ? "tls" : "tcp", host.c_str(), server.tcp_port());
    std::fflush(stdout);
  };
  // Until SIGINT or SIGTERM; SIGHUP reloads the TLS certificate (a renewal) on the way.
  auto wait_for_stop = [&](NetServer& server) {
    int sig = 0;
    for (;;) {
      sigwait(&signals, &sig);
      if (sig != SIGHUP) return sig;
      if (!server.tls()) {
        spdlog::info("SIGHUP: not serving TLS, nothing to reload");
        continue;
      }
      if (Status reloaded = server.ReloadTls(); !reloaded.ok())
        spdlog::error("SIGHUP: TLS reload failed, the old certificate stays: {}",
                      reloaded.message());
    }
  };

  if (role == "edge") {  // viewers only: no streams, no rigs to prepare
    EdgeOptions edge_options;
    edge_options.token = config.hub.token;
    edge_options.token_for_viewing = config.hub.token_for_viewing;
    auto edge = EdgeHub::Start(edge_options, cluster);
    if (!edge.ok()) {
      std::fprintf(stderr, "handcast-server: %s\n", edge.status().ToString().c_str());
      return 2;
    }
    auto server = NetServer::Start(config.net, (*edge)->Hooks());
    if (!server.ok()) {
      std::fprintf(stderr, "handcast-server: %s\n", server.status().ToString().c_str());
      return 2;
    }
    print_urls(**server);
    const int sig = wait_for_stop(**server);
    spdlog::info("{}: closing {} connections", sig == SIGINT ? "SIGINT" : "SIGTERM",
                 (*server)->connection_count());
    (*server)->Stop();
    (*edge)->Stop();
    spdlog::info("stopped");
    return 0;
  }

  spdlog::info("preparing {} streams", config.streams.size());
  auto streams = CreateStreams(config);
  if (!streams.ok()) {
    std::fprintf(stderr, "handcast-server: %s\n", streams.status().ToString().c_str());
    return 2;
  }
  // Set before any network thread runs, read by /metrics only.
  const ComputeNode* compute_for_metrics = nullptr;
  if (role == "compute")
    config.hub.extra_metrics = [&compute_for_metrics](MetricsWriter& w) {
      if (compute_for_metrics) compute_for_metrics->WriteMetrics(w);
    };
  Hub hub(config.hub);
  for (auto& s : *streams) {
    spdlog::info("stream {} (id {}): rig {}, {} levels of detail, {} Hz, {}", s->name(), s->id(),
                 s->rig().name, s->settings().lod_levels.size(), s->settings().rate_hz,
                 s->is_live() ? "live" : "replay of " + s->settings().replay_origin);
    hub.AddStream(std::move(s));
  }
  std::unique_ptr<ComputeNode> compute;
  if (role == "compute") {
    auto started = ComputeNode::Start(hub, cluster);
    if (!started.ok()) {
      std::fprintf(stderr, "handcast-server: %s\n", started.status().ToString().c_str());
      return 2;
    }
    compute = std::move(started).value();
    compute_for_metrics = compute.get();
  }
  auto server = NetServer::Start(config.net, hub.Hooks());
  if (!server.ok()) {
    std::fprintf(stderr, "handcast-server: %s\n", server.status().ToString().c_str());
    return 2;
  }
  hub.Start();
  print_urls(**server);

  const int sig = wait_for_stop(**server);
  spdlog::info("{}: closing {} connections", sig == SIGINT ? "SIGINT" : "SIGTERM",
               (*server)->connection_count());
  if (compute) compute->Stop();  // edges are told the streams are gone (no waiting for a timeout)
  hub.Stop();
  (*server)->Stop();
  spdlog::info("stopped");
  return 0;
}
