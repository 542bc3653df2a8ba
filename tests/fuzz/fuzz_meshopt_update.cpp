// Meshopt updates come from the network (server/codec/meshopt_update.h): a frame or an error,
// never a crash, never a read or write out of bounds, and a refused update changes nothing.
//
// A FrameDecoder holds a keyframe (sequence 1) and a chained update (sequence 2) of a small
// grid mesh; each input is tried as the next update (sequence 3), as a root frame's payload,
// and — so that the fuzzer reaches meshoptimizer's decoder with every header it likes — as the
// vertex codec bytes behind a valid header against the keyframe. Seeds
// (tests/fuzz/seeds/meshopt_update/): the chained update and the one against the keyframe;
// rebuild them with -DHANDCAST_FUZZ_WRITE_SEEDS (see the end).
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include "codec/frame_decoder.h"
#include "codec/frame_encoder.h"
#include "codec/meshopt_update.h"

namespace {

using handcast::FrameCodecOptions;

struct Grid {
  std::vector<glm::vec3> positions, normals;
  std::vector<float> compression;
  std::vector<std::uint32_t> indices;
};

// An 8 × 8 vertex patch, 1 cm apart, gently curved.
Grid MakeGrid(float bend) {
  Grid g;
  constexpr int kSide = 8;
  for (int y = 0; y < kSide; ++y)
    for (int x = 0; x < kSide; ++x) {
      const float fx = 0.01f * static_cast<float>(x), fy = 0.01f * static_cast<float>(y);
      g.positions.emplace_back(fx, fy, bend * fx * fy);
      g.normals.emplace_back(0.0f, 0.0f, 1.0f);
      g.compression.push_back(0.1f * static_cast<float>((x + y) % 10));
    }
  for (int y = 0; y + 1 < kSide; ++y)
    for (int x = 0; x + 1 < kSide; ++x) {
      const auto a = static_cast<std::uint32_t>(y * kSide + x), b = a + 1, c = a + kSide, d = c + 1;
      g.indices.insert(g.indices.end(), {a, b, d, a, d, c});
    }
  return g;
}

FrameCodecOptions Options() {
  FrameCodecOptions o;
  o.box = handcast::QuantizationBoxForReach({0.035f, 0.035f, 0.0f}, 0.1f).value();
  o.compression = true;
  o.delta_format = handcast::DeltaFormat::kFromKeyframe;
  o.meshopt_updates = true;
  return o;
}

struct Payloads {
  std::vector<std::uint8_t> keyframe, chained, update, from_keyframe;
};

const Payloads& Reference() {
  static const Payloads p = [] {
    Payloads out;
    const Grid a = MakeGrid(0.5f), b = MakeGrid(1.0f), c = MakeGrid(2.0f);
    auto enc = handcast::FrameEncoder::Create(Options(), a.indices, a.positions.size());
    if (!enc.ok() ||
        !enc->EncodeKeyframe(a.positions, a.normals, a.compression, out.keyframe, 1).ok() ||
        !enc->EncodeMeshoptUpdate(b.positions, b.compression, out.chained, 2).ok() ||
        !enc->EncodeMeshoptUpdate(c.positions, c.compression, out.update, 3).ok() ||
        !enc->LastMeshoptFromKeyframe().Write(out.from_keyframe).ok())
      __builtin_trap();
    return out;
  }();
  return p;
}

void CheckFrame(const handcast::DecodedFrame& f) {
  const std::size_t n = f.positions_m.size();
  if (n == 0 || f.indices.size() % 3 != 0) __builtin_trap();
  if (!f.compression.empty() && f.compression.size() != n) __builtin_trap();
  for (std::uint32_t i : f.indices)
    if (i >= n) __builtin_trap();
}

handcast::FrameDecoder Holding(const Payloads& ref) {
  handcast::FrameDecoder d(Options());
  if (!d.Decode(ref.keyframe, 1).ok() || !d.Decode(ref.chained, 2).ok()) __builtin_trap();
  return d;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  const Payloads& ref = Reference();

  {
    handcast::FrameDecoder d = Holding(ref);
    const std::vector<glm::vec3> before = d.frame().positions_m;
    if (!d.Decode(bytes, 3).ok() && d.frame().positions_m != before) __builtin_trap();
    CheckFrame(d.frame());
    (void)d.DecodeFramePayload(bytes, true, 4);
    CheckFrame(d.frame());
  }
  {
    // The input as the vertex codec's bytes, behind the header of the real update against the
    // keyframe; the real updates still apply after a refusal.
    handcast::FrameDecoder d = Holding(ref);
    std::vector<std::uint8_t> payload(ref.from_keyframe.begin(),
                                      ref.from_keyframe.begin() + handcast::kMeshoptHeaderBytes);
    payload.insert(payload.end(), bytes.begin(), bytes.end());
    const std::vector<glm::vec3> before = d.frame().positions_m;
    if (!d.Decode(payload, 3).ok()) {
      if (d.frame().positions_m != before) __builtin_trap();
      if (!d.Decode(ref.update, 3).ok()) __builtin_trap();
    }
    CheckFrame(d.frame());
    if (!d.Decode(ref.from_keyframe, 5).ok()) __builtin_trap();
  }
  return 0;
}

#ifdef HANDCAST_FUZZ_WRITE_SEEDS
// c++ -std=c++20 -DHANDCAST_FUZZ_WRITE_SEEDS ... fuzz_meshopt_update.cpp (linked with
// handcast_codec), run in tests/fuzz/seeds/meshopt_update/.
int main() {
  const Payloads& p = Reference();
  auto write = [](const std::string& file, const std::vector<std::uint8_t>& bytes) {
    std::FILE* out = std::fopen(file.c_str(), "wb");
    if (!out) return false;
    std::fwrite(bytes.data(), 1, bytes.size(), out);
    return std::fclose(out) == 0;
  };
  return write("update_chained.bin", p.update) && write("update_from_keyframe.bin", p.from_keyframe)
             ? 0
             : 1;
}
#endif
