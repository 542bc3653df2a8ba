// Rig description files. Assets resolve inside a folder that does not exist, so only
// builtin:finger can load; everything else must be a clean error.
#include <cstdint>
#include <string_view>

#include "rig/rig_config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (text.find("\"/") != std::string_view::npos)
    return 0;  // absolute asset paths: not the parser's concern
  auto r = handcast::LoadRigFromJson(text, "/nonexistent-handcast-fuzz/rig.json");
  if (r.ok() && r->rig.mesh.vertex_count() == 0) __builtin_trap();
  return 0;
}
