// Frame payloads come from the network (clients decode what a server sends): a frame or an
// error, never a crash, never an allocation the claimed counts did not earn.
//
// Each input is tried as a keyframe (DecodeKeyframe), as a kPositions delta (DecodeDelta), and
// as the next frame of a FrameDecoder that already holds a keyframe of a small grid mesh, in
// each delta format, also as a root frame's payload (DecodeFramePayload). Seeds
// (tests/fuzz/seeds/draco_decode/) are a keyframe and one delta of each format of that grid;
// rebuild them with -DHANDCAST_FUZZ_WRITE_SEEDS (see the end).
#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

#include "codec/frame_decoder.h"
#include "codec/frame_encoder.h"

namespace {

using handcast::DeltaFormat;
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

FrameCodecOptions Options(DeltaFormat format) {
  FrameCodecOptions o;
  o.box = handcast::QuantizationBoxForReach({0.035f, 0.035f, 0.0f}, 0.1f).value();
  o.compression = true;
  o.delta_format = format;
  return o;
}

struct Payloads {
  std::vector<std::uint8_t> keyframe[3], delta[3];
};

const DeltaFormat kFormats[3] = {DeltaFormat::kPositions, DeltaFormat::kFromKeyframe,
                                 DeltaFormat::kFromPrevious};

const Payloads& Reference() {
  static const Payloads p = [] {
    Payloads out;
    const Grid a = MakeGrid(0.5f), b = MakeGrid(2.0f);
    for (int f = 0; f < 3; ++f) {
      auto enc =
          handcast::FrameEncoder::Create(Options(kFormats[f]), a.indices, a.positions.size());
      if (!enc.ok() ||
          !enc->EncodeKeyframe(a.positions, a.normals, a.compression, out.keyframe[f]).ok() ||
          !enc->EncodeDelta(b.positions, b.compression, out.delta[f]).ok())
        __builtin_trap();
    }
    return out;
  }();
  return p;
}

void CheckFrame(const handcast::DecodedFrame& f) {
  const std::size_t n = f.positions_m.size();
  if (n == 0 || f.indices.size() % 3 != 0) __builtin_trap();
  if (!f.normals.empty() && f.normals.size() != n) __builtin_trap();
  if (!f.compression.empty() && f.compression.size() != n) __builtin_trap();
  for (std::uint32_t i : f.indices)
    if (i >= n) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  const Payloads& ref = Reference();

  handcast::DecodedFrame frame;
  if (handcast::DecodeKeyframe(bytes, frame).ok()) CheckFrame(frame);

  std::vector<glm::vec3> positions(64);
  std::vector<float> compression(64);
  (void)handcast::DecodeDelta(bytes, positions, compression);

  for (int f = 0; f < 3; ++f) {
    handcast::FrameDecoder decoder(Options(kFormats[f]));
    if (!decoder.Decode(ref.keyframe[f]).ok()) __builtin_trap();
    const std::size_t n = decoder.frame().vertex_count();
    (void)decoder.Decode(bytes);
    CheckFrame(decoder.frame());
    // As a root frame's payload (the root transform, then Draco): the placed frame too.
    (void)decoder.DecodeFramePayload(bytes, true);
    CheckFrame(decoder.frame());
    // The real delta still decodes after any input that left a frame of the grid's shape
    // (an input that was itself a keyframe may have replaced it), unless the input broke a
    // kFromPrevious chain.
    const bool same_shape =
        decoder.frame().vertex_count() == n && decoder.frame().compression.size() == n;
    if (!decoder.Decode(ref.delta[f]).ok() && same_shape &&
        kFormats[f] != DeltaFormat::kFromPrevious)
      __builtin_trap();
  }
  return 0;
}

#ifdef HANDCAST_FUZZ_WRITE_SEEDS
// c++ -std=c++20 -DHANDCAST_FUZZ_WRITE_SEEDS ... fuzz_draco_decode.cpp (linked with
// handcast_codec), run in tests/fuzz/seeds/draco_decode/.
int main() {
  const Payloads& p = Reference();
  const char* names[3] = {"positions", "from_keyframe", "from_previous"};
  auto write = [](const std::string& file, const std::vector<std::uint8_t>& bytes) {
    std::FILE* out = std::fopen(file.c_str(), "wb");
    if (!out) return false;
    std::fwrite(bytes.data(), 1, bytes.size(), out);
    return std::fclose(out) == 0;
  };
  if (!write("keyframe.drc", p.keyframe[0])) return 1;  // the same bytes in every format
  for (int f = 0; f < 3; ++f)
    if (!write(std::string("delta_") + names[f] + ".drc", p.delta[f])) return 1;
  return 0;
}
#endif
