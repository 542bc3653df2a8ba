#include "cluster/cluster_node.h"

#include "cluster/subjects.h"

namespace handcast {

StatusOr<std::unique_ptr<NatsBus>> ConnectClusterNode(const ClusterOptions& options,
                                                      const std::string& role) {
  if (!cluster::ValidNodeName(options.node))
    return InvalidArgument("--node-name: '" + options.node + "' must be 1-64 of A-Z a-z 0-9 _ -");
  NatsOptions nats;
  nats.servers = options.nats;
  nats.creds_file = options.nats_creds;
  nats.ca_file = options.nats_ca;
  nats.name = "handcast-" + role + " " + options.node;
  return NatsBus::Connect(nats);
}

}  // namespace handcast
