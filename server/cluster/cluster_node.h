// What every cluster node (compute or edge) shares: its options and its NATS connection.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "cluster/nats_bus.h"

namespace handcast {

struct ClusterOptions {
  std::vector<std::string> nats;  // nats://[user:password@]host:port or tls://...
  std::string nats_creds;         // --nats-creds: a NATS .creds file ("" : none)
  std::string nats_ca;            // --nats-ca: PEM CA of the NATS servers; TLS to them
  std::string node;               // this node's name (unique in the cluster)
  std::chrono::milliseconds announce_period{500};
  // Edges re-send their interest every second; a level nobody asked for in this long stops.
  std::chrono::milliseconds interest_timeout{3000};
  // An edge takes a compute node for gone after this long without an announcement.
  std::chrono::milliseconds node_timeout{2000};
};

// A cluster node's NATS connection ("handcast-<role> <node>" in the NATS server's list), after
// checking the node name. Both roles start with it.
StatusOr<std::unique_ptr<NatsBus>> ConnectClusterNode(const ClusterOptions& options,
                                                      const std::string& role);

}  // namespace handcast
