// A stream's entry in /api/streams, from its record (PROTOCOL.md section 5): the fields every
// listener reports; the backend adds its own (subscribers, recording, compute node, ...).
#pragma once

#include <nlohmann/json.hpp>

#include "protocol/cpp/message.h"

namespace handcast {

inline nlohmann::json OfferedOptionNames(std::uint32_t options) {
  nlohmann::json names = nlohmann::json::array();
  for (const protocol::NamedOption& o : protocol::kOptionNames)
    if ((options & o.bit) != 0) names.push_back(o.name);
  return names;
}

inline nlohmann::json StreamRecordJson(const protocol::StreamInfo& info) {
  return {{"id", info.stream_id},
          {"name", info.name},
          {"rig", info.rig},
          {"kind", info.kind == protocol::StreamKind::kLive ? "live" : "replay"},
          {"publisher_present", info.publisher_present},
          {"state", static_cast<int>(info.state)},
          {"vertex_counts", info.vertex_counts},
          {"root_frames", info.root_frames},
          // The subscription options offered, by name (PROTOCOL.md section 5, variants).
          {"options", OfferedOptionNames(info.options)}};
}

}  // namespace handcast
