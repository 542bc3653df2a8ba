// Leap recordings (.json.lz) come from users' files: any bytes must decode or fail cleanly,
// within the output bound, never crash or hang.
#include <cstdint>
#include <string_view>

#include "source/lz_string.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  constexpr std::size_t kMaxUnits = 1 << 20;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto out = handcast::LzStringDecompressFromBase64(text, kMaxUnits);
  // UTF-8 of at most kMaxUnits UTF-16 units: at most 3 bytes a unit.
  if (out.ok() && out->size() > 3 * kMaxUnits) __builtin_trap();
  return 0;
}
