// The NATS subjects the cluster roles speak on (PROTOCOL.md section 13 documents them):
//
//   handcast.<node>.announce                 compute → edges: a node's STREAM_LIST, every 0.5 s
//   handcast.<node>.interest                 edges → compute: the (stream, lod) pairs it feeds
//   handcast.<node>.<stream>.<lod>.frame     compute → edges: every encoded FRAME, once
//   handcast.<node>.<stream>.<lod>.keyframe  request → the level's current keyframe (late joiners)
//   handcast.<node>.<stream>.control         request: PLAYBACK_CONTROL → PLAYBACK_STATE or ERROR
//   handcast.<node>.<stream>.state           compute → edges: PLAYBACK_STATE
//
// <node> is the compute node's name; <stream> the stream's name as a subject token (bytes other
// than A-Z a-z 0-9 _ - written %XX, so a name never adds a token or a wildcard). Everything a
// compute node publishes is under handcast.<node>., so NATS can allow each node's credential its
// own node's subjects only (configs/cluster/accounts.conf).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace handcast::cluster {

// What an edge subscribes to for every node's announcements.
inline constexpr char kAnnounceWildcard[] = "handcast.*.announce";
inline constexpr char kStateWildcard[] = "handcast.*.*.state";
// NATS headers on the announcements.
inline constexpr char kNodeHeader[] = "Handcast-Node";
inline constexpr char kClosingHeader[] = "Handcast-Closing";

// Node names: 1-64 of A-Z a-z 0-9 _ -.
bool ValidNodeName(std::string_view name);
std::string SubjectToken(std::string_view name);
std::optional<std::string> NameFromToken(std::string_view token);

std::string FrameSubject(std::string_view node, std::string_view stream, int lod);
std::string KeyframeSubject(std::string_view node, std::string_view stream, int lod);
std::string ControlSubject(std::string_view node, std::string_view stream);
std::string StateSubject(std::string_view node, std::string_view stream);
std::string InterestSubject(std::string_view node);
std::string AnnounceSubject(std::string_view node);

// "handcast.<node>.announce" → the node; nullopt for anything else (or a node name that is not
// one).
std::optional<std::string> ParseAnnounceSubject(std::string_view subject);

// "handcast.<node>.<stream>.state" → node and stream name; nullopt for anything else.
struct StateSubjectParts {
  std::string node, stream;
};
std::optional<StateSubjectParts> ParseStateSubject(std::string_view subject);

// handcast.<node>.interest: {"edge": "e1", "levels": [["hand", 1], ...]} — the levels an edge
// feeds, every second. At most kMaxInterestLevels; names as on the wire (<= 128 bytes).
inline constexpr std::size_t kMaxInterestLevels = 4096;
struct Interest {
  std::string edge;
  std::vector<std::pair<std::string, int>> levels;
};
std::string EncodeInterest(const Interest& interest);
// nullopt for anything that is not such a message (entries of the wrong shape are skipped).
std::optional<Interest> ParseInterest(std::span<const std::uint8_t> bytes);

}  // namespace handcast::cluster
