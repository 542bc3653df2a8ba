// A client's decoder settings from a stream's record (PROTOCOL.md section 5): the quantisation
// grid, bits and per-frame format that FrameDecoder needs for the integer updates
// (kFromKeyframe, the server's default). Header-only: the clients and the integration tests'
// client use it.
#pragma once

#include "codec/frame_codec.h"
#include "codec/frame_decoder.h"
#include "protocol/cpp/message.h"

namespace handcast {

inline FrameCodecOptions CodecOptionsOf(const protocol::StreamInfo& s) {
  FrameCodecOptions o;
  o.box.origin_m = {s.grid_origin_m[0], s.grid_origin_m[1], s.grid_origin_m[2]};
  o.box.range_m = s.grid_range_m;
  o.position_bits = s.position_bits;
  o.compression_bits = s.compression_bits;
  o.compression = s.has_stretch;
  switch (s.delta_format) {
    case protocol::DeltaFormat::kPositions:
      o.delta_format = DeltaFormat::kPositions;
      break;
    case protocol::DeltaFormat::kFromPrevious:
      o.delta_format = DeltaFormat::kFromPrevious;
      break;
    case protocol::DeltaFormat::kFromKeyframe:
      o.delta_format = DeltaFormat::kFromKeyframe;
      break;
  }
  return o;
}

// A decoder for the frames of stream `s`.
inline FrameDecoder DecoderFor(const protocol::StreamInfo& s) {
  return FrameDecoder(CodecOptionsOf(s));
}

}  // namespace handcast
