// The edge role: accepts viewers exactly as the single server does (the same protocol session on
// WebSocket and TCP, the same bounded per-viewer queues, the web viewer at /) and feeds them from
// NATS instead of running streams: it is the session's backend (session/session.h). It learns the
// streams from the compute nodes' announcements, subscribes only to the (stream, level) pairs its
// viewers want, and fans each FRAME out to them as the shared buffer Stream::Tick would have handed
// them.
//
//   - Stream ids are the edge's own (PROTOCOL.md: never reused); frames, states and errors are
//     rewritten from the compute node's ids, so two compute nodes never collide.
//   - A late joiner gets the level's keyframe at once: the one the edge holds, else the compute
//     node's answer to a keyframe request (cluster/compute_node.h).
//   - A compute node silent for `node_timeout` (killed) or saying goodbye: its streams are taken
//     over by another node announcing the same stream name (a standby running the same config,
//     replaying the same log), else removed (STREAM_REMOVED) — viewers are told, not left waiting.
//   - Only what a node says of itself counts: an announcement is taken from
//     handcast.<node>.announce with the same node in its Handcast-Node header (else refused,
//     counted in handcast_edge_refused_announcements_total), and frames are subscribed to per
//     (stream, level) on the subject of the node that announced the stream and owns it now, so
//     frames under a node the edge has not heard announce never reach it (and one of a node that
//     no longer owns the stream is dropped in OnFrame).
//   - PLAYBACK_CONTROL is forwarded to the stream's compute node (the token is checked here);
//     publishing and recording are not served by an edge (ERROR says where to go).
#pragma once

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "cluster/cluster_node.h"
#include "cluster/nats_bus.h"
#include "protocol/cpp/message.h"
#include "session/session.h"

namespace handcast {

struct EdgeOptions {
  std::string token;
  bool token_for_viewing = false;
  std::chrono::milliseconds request_timeout{2000};  // a forwarded PLAYBACK_CONTROL
};

class EdgeHub final : public SessionBackend {
 public:
  static StatusOr<std::unique_ptr<EdgeHub>> Start(const EdgeOptions& options,
                                                  const ClusterOptions& cluster);
  ~EdgeHub() override;
  void Stop();
  NetHooks Hooks() { return session_.Hooks(); }

  // SessionBackend.
  std::uint32_t Capabilities() const override;
  protocol::StreamList List() const override;
  Subscribed Subscribe(const ConnectionPtr& c, const ClientView& client,
                       const protocol::Subscribe& s) override;
  void Unsubscribe(const ConnectionPtr& c, std::uint32_t stream_id) override;
  Refusal RequestKeyframe(const ConnectionPtr& c, const protocol::KeyframeRequest& r) override;
  Refusal Control(const ConnectionPtr& c, const ClientView& client,
                  const protocol::PlaybackControl& pc) override;
  Refusal Record(const ConnectionPtr& c, const ClientView& client,
                 const protocol::RecordControl& r) override;
  Refusal Publish(const ConnectionPtr& c, const ClientView& client,
                  const protocol::PublishSample& p) override;
  void Closed(const ConnectionPtr& c, std::span<const std::uint32_t> subscriptions,
              std::string_view reason) override;
  std::optional<std::string> Unhealthy() const override;
  std::string StreamsJson() const override;
  void WriteMetrics(MetricsWriter& out) const override;

 private:
  using Clock = std::chrono::steady_clock;
  struct Viewer {
    std::weak_ptr<Connection> connection;
    std::uint64_t id = 0;
    std::uint64_t keyframe_sequence = 0;  // the keyframe this viewer holds (0: none)
  };
  struct Feed {        // one (stream, level) this edge receives from NATS
    std::string node;  // the compute node its subscription listens to
    std::unique_ptr<NatsBus::Subscription> subscription;
    SharedBytes keyframe;  // rewritten to the edge's stream id
    std::uint64_t keyframe_sequence = 0;
    std::vector<Viewer> viewers;
  };
  struct Candidate {
    protocol::StreamInfo info;  // as the node announced it (its ids)
    Clock::time_point seen;
  };
  struct RemoteStream {
    std::uint32_t id = 0;  // the edge's
    std::string name;
    std::string owner;  // the compute node whose frames are forwarded
    std::map<std::string, Candidate> nodes;
    std::map<int, Feed> feeds;
    std::optional<protocol::PlaybackState> playback;  // the last one, with the edge's id
    std::vector<std::uint8_t> advertised;             // the STREAM_ADVERTISE last sent
    protocol::StreamInfo Info() const;                // the owner's, with the edge's id
  };
  struct PendingControl {
    std::weak_ptr<Connection> connection;
    std::uint32_t stream_id = 0;
    Clock::time_point deadline;
  };
  using Retired = std::vector<std::unique_ptr<NatsBus::Subscription>>;  // destroyed outside mu_

  EdgeHub(EdgeOptions options, ClusterOptions cluster)
      : options_(std::move(options)),
        cluster_(std::move(cluster)),
        session_(*this, SessionOptions{options_.token, options_.token_for_viewing}) {}
  void OnAnnounce(const NatsMessage& m);
  void OnFrame(const std::string& name, const std::string& node, int lod,
               std::span<const std::uint8_t> bytes, bool reply);
  void OnState(const NatsMessage& m);
  void OnReply(const NatsMessage& m);
  void Loop();
  // Under mu_.
  RemoteStream* FindLocked(std::uint32_t id, const std::string& name);
  protocol::StreamList ListLocked() const;
  void AdvertiseLocked(RemoteStream& s);
  void DropNodeLocked(RemoteStream& s, const std::string& node, Retired& retired,
                      std::vector<std::string>& resubscribe);
  void EraseRemovedLocked(Retired& retired);
  void RemoveViewerLocked(RemoteStream& s, std::uint64_t connection_id, Retired& retired);
  // Outside mu_: subscribes the feeds of stream `name` that have no subscription to their node.
  void ConnectFeeds(const std::string& name);
  void AskKeyframe(const std::string& node, const std::string& name, int lod);
  void PublishInterest();

  EdgeOptions options_;
  ClusterOptions cluster_;
  Session session_;
  std::unique_ptr<NatsBus> bus_;
  std::vector<std::unique_ptr<NatsBus::Subscription>> subscriptions_;  // announce, state, replies
  std::string inbox_;
  mutable std::mutex mu_;
  std::map<std::string, RemoteStream> streams_;  // by name
  std::map<std::uint64_t, PendingControl> pending_;
  std::vector<std::string> resubscribe_;  // streams taken over, for Loop to subscribe anew
  std::uint64_t next_request_ = 1;
  std::uint32_t next_stream_id_ = 1;
  std::thread loop_;
  std::atomic<bool> running_{false};
  std::atomic<std::uint64_t> frames_in_{0}, frames_out_{0}, bad_messages_{0}, takeovers_{0},
      streams_removed_{0}, controls_forwarded_{0}, control_timeouts_{0}, refused_announcements_{0};
};

}  // namespace handcast
