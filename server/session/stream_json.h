// A stream's entry in /api/streams, from its record (PROTOCOL.md section 5): the fields every
// listener reports; the backend adds its own (subscribers, recording, compute node, ...).
#pragma once

#include <nlohmann/json.hpp>

#include "protocol/cpp/message.h"

namespace handcast {

inline nlohmann::json StreamRecordJson(const protocol::StreamInfo& info) {
  return {{"id", info.stream_id},
          {"name", info.name},
          {"rig", info.rig},
          {"kind", info.kind == protocol::StreamKind::kLive ? "live" : "replay"},
          {"publisher_present", info.publisher_present},
          {"state", static_cast<int>(info.state)},
          {"vertex_counts", info.vertex_counts},
          {"root_frames", info.root_frames}};
}

}  // namespace handcast
