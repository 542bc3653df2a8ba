// handcast-server's configuration: a JSON file (configs/*.json) or the embedded default, then
// command-line flags on top. An invalid file fails at start with the file, the field and what
// was expected.
//
//   {"format": "handcast-server", "version": 1,
//    "listen": {"address": "127.0.0.1", "port": 8080, "tcp_port": 8081},
//    "tls": {"cert": "server.crt", "key": "server.key", "handshake_timeout_s": 5}
//           (PEM; both ports then speak TLS only: https/wss and tls://),
//    "security": {"token": "", "token_env": "HANDCAST_TOKEN", "token_for_viewing": false,
//                 "allowed_origins": [] (browser origins allowed besides the server's own),
//                 "max_connections_per_address": 256},
//    "static_root": "../clients/web/dist", "cache_dir": "",
//    "clamp_to_limits": true (out-of-range sample angles clamped and counted; false: refused,
//                       from every source: angles, joint poses, Leap frames, Leap replays),
//    "recordings_dir": "" (RECORD_CONTROL writes live recordings here; empty: off),
//    "publisher_timeout_s": 60 (a live stream whose publisher left is removed and offered anew
//                           after this; 0: it holds the last pose until the publisher returns),
//    "streams": [{"name": "hand", "rig": "rigs/webxr-right.json",
//                 "source": {"type": "leap", "path": "..."} | {"type": "log", "path": "..."} |
//                           {"type": "flex-cycle", "seconds": 4} | {"type": "live"},
//                 "loop": true, "speed": 1.0, "rate_hz": 60, "lods": [0, 1, 2],
//                 "wrinkles": true (with curves: the stream offers viewers the variant
//                             no_wrinkles too; false: no wrinkles, nothing offered),
//                 "stretch": true, "keyframe_interval": 120,
//                 "position_bits": 14,
//                 "delta_format": "from_keyframe" | "positions" | "from_previous",
//                 "codec": {"root_frames": true (the mesh about the hand's root, the root in
//                                          each FRAME: a hand anywhere; false: absolute),
//                           "box": {"origin_m": [x, y, z], "range_m": r} (the quantisation
//                                  cube; default: the rig's reach about its root)},
//                 "bound_m": 10 (joint poses beyond +-bound_m per axis are refused),
//                 "pose_checks": true (joint poses' handedness, order, frames; false: off),
//                 "mirror": false (leap and live sources: true takes the other hand than the
//                           rig's, mirrored across the device's or publisher's x = 0 plane: a
//                           left hand for a right rig; Leap frames, Leap recordings, joint
//                           poses; the rig's own hand is then refused),
//                 "record": "recordings/live.jsonl" (live streams)}]}
//
// A stream's name is 1..128 bytes, unique, without control characters (bytes < 0x20, 0x7f);
// quotes and backslashes are fine. Relative paths are relative to the config file's folder (the
// embedded default: configs/).
#pragma once

#include <string>
#include <vector>

#include "core/status.h"
#include "net/net_server.h"
#include "stream/hub.h"
#include "stream/stream.h"

namespace handcast {

struct StreamConfig {
  StreamSettings settings;
  std::string source_type;  // leap, log, flex-cycle, live
  std::string source_path;  // leap / log
  double flex_cycle_s = 4.0;
};

struct ServerConfig {
  std::string path;  // "" for the embedded default
  NetOptions net;
  HubOptions hub;
  std::string cache_dir;
  std::vector<StreamConfig> streams;
};

// `configs_dir` anchors the embedded default's paths.
ServerConfig DefaultServerConfig(const std::string& configs_dir);
StatusOr<ServerConfig> LoadServerConfig(const std::string& path);
StatusOr<ServerConfig> ParseServerConfig(std::string_view text, const std::string& path);

// A server that listens beyond this machine without TLS sends tokens and viewers' traffic in
// plain text: refused, unless `allow_insecure` (--allow-insecure). Loopback addresses
// (127.0.0.0/8, ::1) need no TLS.
Status CheckExposure(const NetOptions& net, bool allow_insecure);

// Loads each stream's source (Leap conversion, log, generated cycle) and creates the streams.
StatusOr<std::vector<std::unique_ptr<Stream>>> CreateStreams(const ServerConfig& config);

}  // namespace handcast
