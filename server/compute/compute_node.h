// The compute role: a hub's streams (sources, frame pipeline, encoding) published on NATS so edge
// nodes can serve their viewers. Nothing of the frame pipeline changes: for each (stream, level)
// some edge wants, a relay subscribes to the stream like a viewer would, and every FRAME the
// stream makes for it (the one shared buffer) is published once on
// handcast.<node>.<stream>.<lod>.frame. The node also
//   - announces its streams (STREAM_LIST) on handcast.<node>.announce every `announce_period`, and
//   says
//     goodbye when it stops, so an edge knows a killed node by its silence;
//   - answers keyframe requests with the level's current keyframe (a late joiner on an edge gets
//     the topology at once; the keyframe is the one the updates refer to, held right here, so no
//     JetStream or key-value store has to keep a copy in step);
//   - applies PLAYBACK_CONTROL requests from edges and publishes PLAYBACK_STATE;
//   - encodes a level only while an edge asked for it in the last `interest_timeout`.
// Publishers and viewers can still connect to the node itself, as to the single server.
#pragma once

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cluster/cluster_node.h"
#include "stream/hub.h"

namespace handcast {

class ComputeNode {
 public:
  // `hub` outlives the node; its streams are fixed (Hub::Start may come before or after).
  static StatusOr<std::unique_ptr<ComputeNode>> Start(Hub& hub, const ClusterOptions& options);
  ~ComputeNode();
  // Announces that this node's streams are gone, then disconnects.
  void Stop();
  void WriteMetrics(MetricsWriter& out) const;

 private:
  class Relay;
  struct Level {
    Stream* stream = nullptr;
    int lod = 0;
    std::shared_ptr<Relay> relay;  // subscribed to the stream while someone wants the level
    std::map<std::string, std::chrono::steady_clock::time_point> wanted_by;  // edge → last interest
  };
  ComputeNode(Hub& hub, ClusterOptions options) : hub_(hub), options_(std::move(options)) {}
  void Loop();
  void Announce(bool closing);
  void OnInterest(const NatsMessage& m);
  void OnKeyframeRequest(Level& level, const NatsMessage& m);
  void OnControl(Stream* stream, const NatsMessage& m);
  void ExpireInterest();
  // Under mu_: `edge` wants the level; starts its relay if it is not running.
  void Want(Level& level, const std::string& edge, std::chrono::steady_clock::time_point now);
  Level* FindLevel(const std::string& stream, int lod);

  Hub& hub_;
  ClusterOptions options_;
  std::unique_ptr<NatsBus> bus_;
  std::vector<std::unique_ptr<NatsBus::Subscription>> subscriptions_;
  mutable std::mutex mu_;
  std::vector<std::unique_ptr<Level>> levels_;  // fixed after Start; relay and wanted_by under mu_
  std::thread loop_;
  std::atomic<bool> running_{false};
  std::atomic<std::uint64_t> frames_published_{0}, bytes_published_{0}, keyframe_requests_{0},
      control_requests_{0}, interest_messages_{0}, bad_messages_{0};
};

}  // namespace handcast
