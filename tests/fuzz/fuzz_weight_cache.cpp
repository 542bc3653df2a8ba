// Weight cache files are read back from disk, where anything may have happened to them.
#include <cstdint>
#include <string_view>

#include "weights/weight_cache.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  for (std::uint64_t key : {std::uint64_t{0}, std::uint64_t{0x1234567890abcdefull}}) {
    auto w = handcast::DecodeWeightCache(bytes, key, 16, 6);
    if (w.ok() && !handcast::ValidateSkinWeights(*w, 16, 6).ok()) __builtin_trap();
  }
  return 0;
}
