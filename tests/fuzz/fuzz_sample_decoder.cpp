// The server's whole path for a publisher's sample, from the bytes of a PUBLISH_SAMPLE to a joint
// sample: protocol decode (envelope and binary bodies), then the stream's SampleDecoder (the
// canonical JSON, compact angles, WebXR joint poses, Leap v6 frames), for the WebXR right hand
// (the rig every format applies to; the builtin finger when the npm asset is not installed).
// Any bytes give a sample or an error, never a crash or a hang, and a sample has finite angles.
// Input: one flags byte, then the message payload (the 8-byte header is built around it).
#include <cmath>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "protocol/cpp/codec.h"
#include "rig/builtin_finger.h"
#include "rig/rig_config.h"
#include "stream/sample_source.h"

namespace {

handcast::Rig FuzzRig() {
  auto loaded =
      handcast::LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
  return loaded.ok() ? loaded->rig : handcast::MakeBuiltinFinger();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const handcast::Rig rig = FuzzRig();
  static const handcast::SampleDecoder decoder(rig);
  if (size < 1 || size > 65536) return 0;
  const std::uint32_t length = static_cast<std::uint32_t>(size - 1);
  std::vector<std::uint8_t> message = {
      handcast::protocol::kMagic,
      1,
      static_cast<std::uint8_t>(handcast::protocol::MessageType::kPublishSample),
      data[0],
      static_cast<std::uint8_t>(length),
      static_cast<std::uint8_t>(length >> 8),
      static_cast<std::uint8_t>(length >> 16),
      static_cast<std::uint8_t>(length >> 24)};
  message.insert(message.end(), data + 1, data + size);
  auto m = handcast::protocol::DecodeMessage(message);
  if (!m.ok()) return 0;
  const auto* p = std::get_if<handcast::protocol::PublishSample>(&*m);
  if (!p) __builtin_trap();  // a PUBLISH_SAMPLE header decodes to a PUBLISH_SAMPLE or fails
  handcast::JointSample sample;
  auto r = decoder.Decode(p->body, &sample);
  if (!r.ok() || !r->has_sample) return 0;
  for (const auto& a : sample.angles_rad)
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(a[k])) __builtin_trap();
  if (!std::isfinite(sample.root_position_m.x) || !std::isfinite(sample.root_rotation.w))
    __builtin_trap();
  return 0;
}
