#include "protocol/cpp/codec.h"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <string>
#include <string_view>
#include <type_traits>

#include "protocol/cpp/utf8.h"

namespace handcast::protocol {

namespace {

// Flag bits each type defines (PROTOCOL.md section 4); any other bit is malformed.
std::uint8_t DefinedFlags(MessageType type) {
  switch (type) {
    case MessageType::kError:
      return 0x01;
    case MessageType::kSubscribe:
      return 0x0F;
    case MessageType::kFrame:
      return 0x1F;
    case MessageType::kPlaybackState:
      return 0x03;
    case MessageType::kPublishSample:
      return 0x01;
    case MessageType::kFrameAck:
      return 0x01;
    default:
      return 0x00;
  }
}

constexpr std::uint8_t kFlagErrorClosing = 0x01;
constexpr std::uint8_t kFlagWantStretch = 0x01, kFlagWantNormals = 0x02, kFlagAutoLod = 0x04,
                       kFlagOptions = 0x08;
constexpr std::uint8_t kFlagKeyframe = 0x01, kFlagStretch = 0x02, kFlagNormals = 0x04,
                       kFlagRoot = 0x08, kFlagAck = 0x10;
constexpr std::uint8_t kFlagPlaying = 0x01, kFlagLoop = 0x02;
constexpr std::uint8_t kFlagHasRoot = 0x01;
constexpr std::uint8_t kFlagCounted = 0x01;
constexpr std::uint8_t kRecordHasStretch = 0x01, kRecordPublisherPresent = 0x02,
                       kRecordRecording = 0x04, kRecordRootFrames = 0x08, kRecordOptions = 0x10;

// Wire sizes used to bound counts before anything is reserved.
constexpr std::size_t kGridBytes = 4 * 4 + 1 + 1 + 1;  // the stream record's grid
constexpr std::size_t kMinStreamRecordBytes = 4 + 1 + 1 + 1 + (2 + 1) + 2 + 1 + 4 + kGridBytes;
constexpr std::size_t kJointAnglesBytes = 2 + 3 * 4;
constexpr std::size_t kJointPoseBytes = 2 + 7 * 4;
constexpr std::size_t kRootBytes = 7 * 4;

std::string Hex8(unsigned v) {
  char buffer[8];
  std::snprintf(buffer, sizeof buffer, "0x%02x", v & 0xffu);
  return buffer;
}

std::string TypeLabel(std::uint8_t type) {
  const char* name = MessageTypeName(static_cast<MessageType>(type));
  return name != nullptr ? std::string(name) : "type " + Hex8(type);
}

Status ToStatus(ErrorCode code, std::string message) {
  switch (code) {
    case ErrorCode::kUnsupportedVersion:
      return Unsupported(std::move(message));
    case ErrorCode::kTooLarge:
    case ErrorCode::kBadSample:
      return InvalidArgument(std::move(message));
    default:
      return ParseError(std::move(message));
  }
}

Status Fail(ErrorCode code, std::string message, ErrorCode* error) {
  if (error != nullptr) *error = code;
  return ToStatus(code, std::move(message));
}

template <typename T>
T LoadLe(const std::uint8_t* p) {
  using U = std::conditional_t<
      sizeof(T) == 8, std::uint64_t,
      std::conditional_t<sizeof(T) == 4, std::uint32_t,
                         std::conditional_t<sizeof(T) == 2, std::uint16_t, std::uint8_t>>>;
  U v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<U>(static_cast<U>(p[i]) << (8 * i));
  return std::bit_cast<T>(v);
}

template <typename T>
void StoreLe(T value, std::uint8_t* p) {
  using U = std::conditional_t<
      sizeof(T) == 8, std::uint64_t,
      std::conditional_t<sizeof(T) == 4, std::uint32_t,
                         std::conditional_t<sizeof(T) == 2, std::uint16_t, std::uint8_t>>>;
  const U v = std::bit_cast<U>(value);
  for (std::size_t i = 0; i < sizeof(T); ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

// --- Decoding ---------------------------------------------------------------------------
// A cursor over one payload. The first failure sticks (later reads return zeros and do not
// move), so decoders read straight through and check failed() where a value decides what to
// read next. `fault_` is the code of a failure: kMalformed for the envelope, kBadSample inside
// a sample body.
class Reader {
 public:
  Reader(std::span<const std::uint8_t> payload, MessageType type)
      : data_(payload.data()), size_(payload.size()), type_(type) {}

  bool failed() const { return code_ != ErrorCode::kNone; }
  std::size_t remaining() const { return failed() ? 0 : size_ - pos_; }
  void set_fault(ErrorCode code) { fault_ = code; }
  static constexpr std::size_t kNoIndex = static_cast<std::size_t>(-1);
  // Names failures inside a record: "streams[3].name", or "stream.name" with kNoIndex.
  void set_record(const char* array, std::size_t index) { record_array_ = array, record_ = index; }
  void clear_record() { record_array_ = nullptr; }

  void Fail(std::string_view field, const std::string& what) { Fail(fault_, field, what); }
  void Fail(ErrorCode code, std::string_view field, const std::string& what) {
    if (failed()) return;
    code_ = code;
    message_ = MessageTypeName(type_);
    message_ += '.';
    if (record_array_ != nullptr) {
      message_ += record_array_;
      if (record_ != kNoIndex) message_ += '[' + std::to_string(record_) + ']';
      message_ += '.';
    }
    message_.append(field);
    message_ += ": ";
    message_ += what;
  }

  bool Need(std::size_t n, std::string_view field) {
    if (failed()) return false;
    if (size_ - pos_ < n) {
      Fail(field, "truncated: needs " + std::to_string(n) + " bytes, " +
                      std::to_string(size_ - pos_) + " left");
      return false;
    }
    return true;
  }

  template <typename T>
  T Load(std::string_view field) {
    if (!Need(sizeof(T), field)) return T{};
    const T v = LoadLe<T>(data_ + pos_);
    pos_ += sizeof(T);
    return v;
  }
  std::uint8_t U8(std::string_view f) { return Load<std::uint8_t>(f); }
  std::uint16_t U16(std::string_view f) { return Load<std::uint16_t>(f); }
  std::uint32_t U32(std::string_view f) { return Load<std::uint32_t>(f); }
  std::uint64_t U64(std::string_view f) { return Load<std::uint64_t>(f); }
  // Raw f32: the caller checks finiteness, naming the element.
  float F32(std::string_view f) { return Load<float>(f); }
  double FiniteF64(std::string_view field) {
    const double v = Load<double>(field);
    if (!std::isfinite(v)) Fail(field, "not a finite number");
    return v;
  }

  std::uint32_t StreamId(std::string_view field) {
    const std::uint32_t id = U32(field);
    if (!failed() && id == 0) Fail(field, "0; stream ids start at 1");
    return id;
  }

  std::string Str(std::string_view field, std::size_t max_bytes, bool non_empty = false) {
    const std::uint16_t n = U16(field);
    if (failed()) return {};
    if (n > max_bytes) {
      Fail(field, std::to_string(n) + " bytes, the limit is " + std::to_string(max_bytes));
      return {};
    }
    if (!Need(n, field)) return {};
    std::string s(reinterpret_cast<const char*>(data_ + pos_), n);
    pos_ += n;
    if (non_empty && s.empty()) Fail(field, "empty");
    if (!IsValidUtf8(s)) Fail(field, "not valid UTF-8");
    return s;
  }

  // UTF-8 text to the end of the payload.
  std::string Text(std::string_view field, bool non_empty) {
    if (failed()) return {};
    std::string s(reinterpret_cast<const char*>(data_ + pos_), size_ - pos_);
    pos_ = size_;
    if (non_empty && s.empty()) Fail(field, "empty");
    if (!IsValidUtf8(s)) Fail(field, "not valid UTF-8");
    return s;
  }

  std::span<const std::uint8_t> Rest() {
    if (failed()) return {};
    std::span<const std::uint8_t> rest(data_ + pos_, size_ - pos_);
    pos_ = size_;
    return rest;
  }

  void End() {
    if (!failed() && pos_ != size_)
      Fail(ErrorCode::kMalformed, "payload",
           std::to_string(size_ - pos_) + " bytes after the last field");
  }

  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  MessageType type_;
  ErrorCode fault_ = ErrorCode::kMalformed;
  ErrorCode code_ = ErrorCode::kNone;
  std::string message_;
  const char* record_array_ = nullptr;
  std::size_t record_ = 0;
};

void CheckRoles(Reader& r, std::uint8_t roles) {
  if (r.failed()) return;
  if (roles == 0)
    r.Fail("roles", "0; at least one of viewer 0x01, publisher 0x02, controller 0x04");
  if ((roles & ~kAllRoles) != 0) r.Fail("roles", Hex8(roles) + " has bits other than 0x07");
}

template <typename Enum>
Enum ReadEnum(Reader& r, std::string_view field, const char* (*name)(Enum)) {
  const std::uint8_t v = r.U8(field);
  if (!r.failed() && name(static_cast<Enum>(v)) == nullptr)
    r.Fail(field, std::to_string(v) + " is not a defined value");
  return static_cast<Enum>(v);
}

void ReadStreamRef(Reader& r, std::uint32_t& id, std::string& name) {
  id = r.U32("stream_id");
  name = r.Str("stream_name", kMaxNameBytes);
  if (!r.failed() && (id != 0) == !name.empty())
    r.Fail("stream_id", id != 0 ? "and stream_name both set; exactly one names the stream"
                                : "0 and stream_name empty; exactly one names the stream");
}

// The u32 `options` a flag announces (SUBSCRIBE, the stream record): never 0, so that a message
// has one encoding (no options: the flag clear, no field).
std::uint32_t ReadOptions(Reader& r) {
  const std::uint32_t options = r.U32("options");
  if (!r.failed() && options == 0)
    r.Fail("options", "0 with its flag set (no options: flag clear)");
  return options;
}

StreamInfo ReadStreamInfo(Reader& r) {
  StreamInfo s;
  s.stream_id = r.StreamId("stream_id");
  const std::uint8_t flags = r.U8("flags");
  if (!r.failed() && (flags & ~0x1F) != 0)
    r.Fail("flags", Hex8(flags) + " has bits other than 0x1f");
  s.has_stretch = (flags & kRecordHasStretch) != 0;
  s.root_frames = (flags & kRecordRootFrames) != 0;
  s.publisher_present = (flags & kRecordPublisherPresent) != 0;
  s.recording = (flags & kRecordRecording) != 0;
  s.kind = ReadEnum(r, "kind", StreamKindName);
  s.state = ReadEnum(r, "state", StreamStateName);
  s.name = r.Str("name", kMaxNameBytes, /*non_empty=*/true);
  s.rig = r.Str("rig", kMaxNameBytes);
  const std::uint8_t lods = r.U8("lod_count");
  if (!r.failed() && (lods == 0 || lods > kMaxLods))
    r.Fail("lod_count", std::to_string(lods) + ", expected 1.." + std::to_string(kMaxLods));
  if (!r.Need(std::size_t{4} * lods, "vertex_counts")) return s;
  s.vertex_counts.resize(lods);
  for (auto& n : s.vertex_counts) n = r.U32("vertex_counts");
  for (std::size_t a = 0; a < 3; ++a) {
    s.grid_origin_m[a] = r.F32("grid_origin_m");
    if (!r.failed() && !std::isfinite(s.grid_origin_m[a]))
      r.Fail("grid_origin_m[" + std::to_string(a) + "]", "not a finite number");
  }
  s.grid_range_m = r.F32("grid_range_m");
  if (!r.failed() && !(std::isfinite(s.grid_range_m) && s.grid_range_m > 0.0f))
    r.Fail("grid_range_m", "expected a finite number > 0");
  s.position_bits = r.U8("position_bits");
  if (!r.failed() && (s.position_bits < kMinPositionBits || s.position_bits > kMaxPositionBits))
    r.Fail("position_bits", std::to_string(s.position_bits) + ", expected " +
                                std::to_string(kMinPositionBits) + ".." +
                                std::to_string(kMaxPositionBits));
  s.compression_bits = r.U8("compression_bits");
  if (!r.failed() &&
      (s.compression_bits < kMinCompressionBits || s.compression_bits > kMaxCompressionBits))
    r.Fail("compression_bits", std::to_string(s.compression_bits) + ", expected " +
                                   std::to_string(kMinCompressionBits) + ".." +
                                   std::to_string(kMaxCompressionBits));
  s.delta_format = ReadEnum(r, "delta_format", DeltaFormatName);
  if ((flags & kRecordOptions) != 0) s.options = ReadOptions(r);
  return s;
}

FrameHeader ReadFrameHeader(Reader& r, std::uint8_t flags) {
  FrameHeader h;
  h.keyframe = (flags & kFlagKeyframe) != 0;
  h.stretch = (flags & kFlagStretch) != 0;
  h.normals = (flags & kFlagNormals) != 0;
  h.root = (flags & kFlagRoot) != 0;
  h.ack = (flags & kFlagAck) != 0;
  h.stream_id = r.StreamId("stream_id");
  h.sequence = r.U64("sequence");
  h.lod = r.U8("lod");
  h.capture_us = r.U64("capture_us");
  h.receipt_us = r.U64("receipt_us");
  h.encode_done_us = r.U64("encode_done_us");
  h.dropped_since_last = r.U32("dropped_since_last");
  h.send_us = r.U64("send_us");
  return h;
}

// FRAME flag root: the payload starts with 7 finite f32 (PROTOCOL.md section 5, FRAME).
void CheckFrameRoot(Reader& r, const FrameHeader& h, std::span<const std::uint8_t> payload) {
  if (r.failed() || !h.root) return;
  if (payload.size() < kFrameRootBytes) {
    r.Fail("root", "flag root with a payload of " + std::to_string(payload.size()) +
                       " bytes; the root transform alone is " + std::to_string(kFrameRootBytes));
    return;
  }
  for (std::size_t i = 0; i < 7; ++i) {
    const float v = LoadLe<float>(payload.data() + 4 * i);
    if (!std::isfinite(v)) {
      r.Fail(i < 3 ? "root.position_m[" + std::to_string(i) + "]"
                   : "root.rotation[" + std::to_string(i - 3) + "]",
             "not a finite number");
      return;
    }
  }
}

constexpr std::size_t kNoJoint = static_cast<std::size_t>(-1);

bool AllFinite(std::span<const float> values) {
  return std::all_of(values.begin(), values.end(), [](float v) { return std::isfinite(v); });
}

void ReadFloats(Reader& r, std::span<float> out, std::string_view array, std::size_t joint,
                const char* field) {
  for (float& v : out) v = r.F32(field);
  if (r.failed() || AllFinite(out)) return;
  for (std::size_t k = 0; k < out.size(); ++k) {
    if (!std::isfinite(out[k])) {
      std::string where = std::string(array);
      if (joint != kNoJoint) where += '[' + std::to_string(joint) + ']';
      r.Fail(where + '.' + field + '[' + std::to_string(k) + ']', "not a finite number");
      return;
    }
  }
}

// The joint count of a binary body, checked against the bytes that follow (exactly: the body
// ends the payload) before anything is reserved.
std::size_t ReadJointCount(Reader& r, std::size_t joint_bytes, std::size_t extra_bytes) {
  const std::uint16_t count = r.U16("joint_count");
  if (r.failed()) return 0;
  if (count > kMaxSampleJoints) {
    r.Fail("joint_count",
           std::to_string(count) + ", the limit is " + std::to_string(kMaxSampleJoints));
    return 0;
  }
  const std::size_t need = count * joint_bytes + extra_bytes;
  if (r.remaining() != need) {
    r.Fail("joints", std::to_string(count) + " joints" + (extra_bytes ? " and the root" : "") +
                         " take " + std::to_string(need) + " bytes, " +
                         std::to_string(r.remaining()) + " present");
    return 0;
  }
  return count;
}

SampleBody ReadSampleBody(Reader& r, SampleFormat format, bool has_root) {
  switch (format) {
    case SampleFormat::kJson:
      return SampleJson{r.Text("text", /*non_empty=*/true)};
    case SampleFormat::kLeap:
      return SampleLeap{r.Text("text", /*non_empty=*/true)};
    case SampleFormat::kAngles: {
      SampleAngles body;
      const std::size_t count = ReadJointCount(r, kJointAnglesBytes, has_root ? kRootBytes : 0);
      if (r.failed()) return body;
      body.joints.resize(count);
      for (std::size_t i = 0; i < count; ++i) {
        body.joints[i].index = r.U16("joints.index");
        ReadFloats(r, body.joints[i].angles_rad, "joints", i, "angles_rad");
      }
      if (has_root) {
        RootPose root;
        ReadFloats(r, root.position_m, "root", kNoJoint, "position_m");
        ReadFloats(r, root.rotation, "root", kNoJoint, "rotation");
        body.root = root;
      }
      return body;
    }
    case SampleFormat::kJointPoses: {
      SampleJointPoses body;
      const std::size_t count = ReadJointCount(r, kJointPoseBytes, 0);
      if (r.failed()) return body;
      body.joints.resize(count);
      for (std::size_t i = 0; i < count; ++i) {
        body.joints[i].index = r.U16("joints.index");
        ReadFloats(r, body.joints[i].position_m, "joints", i, "position_m");
        ReadFloats(r, body.joints[i].orientation, "joints", i, "orientation");
      }
      return body;
    }
  }
  return SampleJson{};
}

Message ReadPayload(Reader& r, MessageType type, std::uint8_t flags) {
  switch (type) {
    case MessageType::kHello: {
      Hello m;
      m.protocol_version = r.U16("protocol_version");
      m.roles = r.U8("roles");
      CheckRoles(r, m.roles);
      m.capabilities = r.U32("capabilities");
      m.token = r.Str("token", kMaxTokenBytes);
      m.client_name = r.Str("client_name", kMaxNameBytes);
      return m;
    }
    case MessageType::kWelcome: {
      Welcome m;
      m.protocol_version = r.U16("protocol_version");
      m.roles = r.U8("roles");
      CheckRoles(r, m.roles);
      m.session_id = r.U64("session_id");
      m.capabilities = r.U32("capabilities");
      m.server_time_us = r.U64("server_time_us");
      return m;
    }
    case MessageType::kError: {
      Error m;
      m.closing = (flags & kFlagErrorClosing) != 0;
      m.code = static_cast<ErrorCode>(r.U16("code"));
      m.related_type = r.U8("related_type");
      m.stream_id = r.U32("stream_id");
      m.text = r.Str("text", kMaxErrorTextBytes);
      return m;
    }
    case MessageType::kPing:
      return Ping{r.U64("send_us")};
    case MessageType::kPong: {
      Pong m;
      m.ping_send_us = r.U64("ping_send_us");
      m.receive_us = r.U64("receive_us");
      m.send_us = r.U64("send_us");
      return m;
    }
    case MessageType::kStatus:
      return StatusReport{r.Text("text", /*non_empty=*/false)};
    case MessageType::kStreamList: {
      StreamList m;
      const std::uint16_t count = r.U16("count");
      if (!r.failed() && count * kMinStreamRecordBytes > r.remaining()) {
        r.Fail("count", std::to_string(count) + " records need at least " +
                            std::to_string(count * kMinStreamRecordBytes) + " bytes, " +
                            std::to_string(r.remaining()) + " left");
      }
      if (r.failed()) return m;
      m.streams.reserve(count);
      for (std::size_t i = 0; i < count && !r.failed(); ++i) {
        r.set_record("streams", i);
        m.streams.push_back(ReadStreamInfo(r));
      }
      r.clear_record();
      return m;
    }
    case MessageType::kStreamAdvertise: {
      r.set_record("stream", Reader::kNoIndex);
      StreamAdvertise m{ReadStreamInfo(r)};
      r.clear_record();
      return m;
    }
    case MessageType::kStreamRemoved:
      return StreamRemoved{r.StreamId("stream_id")};
    case MessageType::kSubscribe: {
      Subscribe m;
      m.want_stretch = (flags & kFlagWantStretch) != 0;
      m.want_normals = (flags & kFlagWantNormals) != 0;
      m.auto_lod = (flags & kFlagAutoLod) != 0;
      ReadStreamRef(r, m.stream_id, m.stream_name);
      m.lod = r.U8("lod");
      if ((flags & kFlagOptions) != 0) m.options = ReadOptions(r);
      return m;
    }
    case MessageType::kUnsubscribe:
      return Unsubscribe{r.StreamId("stream_id")};
    case MessageType::kKeyframeRequest:
      return KeyframeRequest{r.StreamId("stream_id")};
    case MessageType::kFrame: {
      Frame m;
      m.header = ReadFrameHeader(r, flags);
      const auto payload = r.Rest();
      CheckFrameRoot(r, m.header, payload);
      m.payload.assign(payload.begin(), payload.end());
      return m;
    }
    case MessageType::kFrameAck: {
      FrameAck m;
      m.stream_id = r.StreamId("stream_id");
      m.sequence = r.U64("sequence");
      if (!r.failed() && m.sequence == 0) r.Fail("sequence", "0; FRAME sequences start at 1");
      m.lod = r.U8("lod");
      if (!r.failed() && m.lod >= kMaxLods)
        r.Fail("lod", std::to_string(m.lod) + ", expected 0.." + std::to_string(kMaxLods - 1));
      m.bytes = r.U32("bytes");
      m.decode_us = r.U32("decode_us");
      m.send_us = r.U64("send_us");
      if (flags & kFlagCounted) {
        m.frames = r.U16("frames");
        if (!r.failed() && m.frames == 0)
          r.Fail("frames", "0; a counted FRAME_ACK covers at least the FRAME it names");
      }
      return m;
    }
    case MessageType::kPlaybackControl: {
      PlaybackControl m;
      m.stream_id = r.StreamId("stream_id");
      m.action = ReadEnum(r, "action", PlaybackActionName);
      m.value = r.FiniteF64("value");
      return m;
    }
    case MessageType::kPlaybackState: {
      PlaybackState m;
      m.playing = (flags & kFlagPlaying) != 0;
      m.loop = (flags & kFlagLoop) != 0;
      m.stream_id = r.StreamId("stream_id");
      m.speed = r.FiniteF64("speed");
      m.position_s = r.FiniteF64("position_s");
      m.duration_s = r.FiniteF64("duration_s");
      return m;
    }
    case MessageType::kRecordControl: {
      RecordControl m;
      m.stream_id = r.StreamId("stream_id");
      m.action = ReadEnum(r, "action", RecordActionName);
      m.name = r.Str("name", kMaxNameBytes);
      return m;
    }
    case MessageType::kPublishSample: {
      PublishSample m;
      ReadStreamRef(r, m.stream_id, m.stream_name);
      const SampleFormat format = ReadEnum(r, "format", SampleFormatName);
      const bool has_root = (flags & kFlagHasRoot) != 0;
      if (!r.failed() && has_root && format != SampleFormat::kAngles)
        r.Fail("flags", "has_root is defined for format angles only, not " +
                            std::string(SampleFormatName(format)));
      m.capture_us = r.U64("capture_us");
      if (r.failed()) return m;
      r.set_fault(ErrorCode::kBadSample);
      m.body = ReadSampleBody(r, format, has_root);
      return m;
    }
  }
  return Ping{};  // not reached: the caller checked the type
}

// Header checks shared by DecodeHeader and DecodeMessage; `error` is always set on failure.
StatusOr<Header> CheckHeader(std::span<const std::uint8_t> bytes, std::size_t max_message_bytes,
                             ErrorCode* error) {
  if (bytes.size() < kHeaderBytes)
    return Fail(ErrorCode::kMalformed,
                "header: " + std::to_string(bytes.size()) + " bytes, a message starts with 8",
                error);
  if (bytes[0] != kMagic)
    return Fail(ErrorCode::kMalformed,
                "header.magic: " + Hex8(bytes[0]) + ", expected 0xc8 (not a handcast message)",
                error);
  if (bytes[1] != kHeaderVersion)
    return Fail(ErrorCode::kUnsupportedVersion,
                "header.version: " + std::to_string(bytes[1]) +
                    ", this peer reads version 1 (protocol versions " +
                    std::to_string(kMinProtocolVersion) + ".." +
                    std::to_string(kMaxProtocolVersion) + ", WebSocket subprotocol " +
                    kWebSocketSubprotocol + ")",
                error);
  Header h;
  h.type = bytes[2];
  h.flags = bytes[3];
  h.payload_length = LoadLe<std::uint32_t>(bytes.data() + 4);
  const std::size_t limit = std::min(MessageSizeLimit(h.type), max_message_bytes);
  if (h.message_bytes() > limit)
    return Fail(ErrorCode::kTooLarge,
                TypeLabel(h.type) + ": " + std::to_string(h.message_bytes()) +
                    " bytes, the limit is " + std::to_string(limit),
                error);
  return h;
}

// Length, type and flags: what DecodeMessage checks after the header, before the fields.
Status CheckEnvelope(const Header& h, std::size_t size, ErrorCode* error) {
  if (size - kHeaderBytes != h.payload_length)
    return Fail(ErrorCode::kMalformed,
                TypeLabel(h.type) + ": payload_length " + std::to_string(h.payload_length) + ", " +
                    std::to_string(size - kHeaderBytes) + " bytes follow the header",
                error);
  if (!IsKnownMessageType(h.type))
    return Fail(ErrorCode::kMalformed,
                "header.type: " + Hex8(h.type) + " is not a message type of protocol v1", error);
  const auto type = static_cast<MessageType>(h.type);
  const std::uint8_t undefined = h.flags & ~DefinedFlags(type);
  if (undefined != 0)
    return Fail(ErrorCode::kMalformed,
                std::string(MessageTypeName(type)) + ".flags: " + Hex8(h.flags) + ": bits " +
                    Hex8(undefined) + " are not defined",
                error);
  return Status::Ok();
}

// --- Encoding ---------------------------------------------------------------------------
class Writer {
 public:
  explicit Writer(std::vector<std::uint8_t>& out) : out_(out) {}

  template <typename T>
  void Put(T v) {
    const std::size_t at = out_.size();
    out_.resize(at + sizeof(T));
    StoreLe(v, out_.data() + at);
  }
  void U8(std::uint8_t v) { out_.push_back(v); }
  void U16(std::uint16_t v) { Put(v); }
  void U32(std::uint32_t v) { Put(v); }
  void U64(std::uint64_t v) { Put(v); }
  void F32(float v) { Put(v); }
  void F64(double v) { Put(v); }
  void Bytes(const void* data, std::size_t n) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    out_.insert(out_.end(), p, p + n);
  }
  // A str field. Its limit is the decoder's to enforce; only a length beyond u16 is cut here,
  // so the output stays well framed whatever it is given.
  void Str(std::string_view s) {
    s = TruncateUtf8(s, 0xFFFF);
    U16(static_cast<std::uint16_t>(s.size()));
    Bytes(s.data(), s.size());
  }
  void Text(std::string_view s) { Bytes(s.data(), s.size()); }

 private:
  std::vector<std::uint8_t>& out_;
};

template <typename T>
std::uint8_t Bit(bool on, T bit) {
  return on ? static_cast<std::uint8_t>(bit) : std::uint8_t{0};
}

void WriteStreamInfo(Writer& w, const StreamInfo& s) {
  w.U32(s.stream_id);
  w.U8(Bit(s.has_stretch, kRecordHasStretch) | Bit(s.publisher_present, kRecordPublisherPresent) |
       Bit(s.recording, kRecordRecording) | Bit(s.root_frames, kRecordRootFrames) |
       Bit(s.options != 0, kRecordOptions));
  w.U8(static_cast<std::uint8_t>(s.kind));
  w.U8(static_cast<std::uint8_t>(s.state));
  w.Str(s.name);
  w.Str(s.rig);
  const std::size_t lods = std::min<std::size_t>(s.vertex_counts.size(), 0xFF);
  w.U8(static_cast<std::uint8_t>(lods));
  for (std::size_t i = 0; i < lods; ++i) w.U32(s.vertex_counts[i]);
  for (float v : s.grid_origin_m) w.F32(v);
  w.F32(s.grid_range_m);
  w.U8(s.position_bits);
  w.U8(s.compression_bits);
  w.U8(static_cast<std::uint8_t>(s.delta_format));
  if (s.options != 0) w.U32(s.options);
}

void WriteFrameFields(Writer& w, const FrameHeader& h) {
  w.U32(h.stream_id);
  w.U64(h.sequence);
  w.U8(h.lod);
  w.U64(h.capture_us);
  w.U64(h.receipt_us);
  w.U64(h.encode_done_us);
  w.U32(h.dropped_since_last);
  w.U64(h.send_us);
}

std::uint8_t FrameFlags(const FrameHeader& h) {
  return Bit(h.keyframe, kFlagKeyframe) | Bit(h.stretch, kFlagStretch) |
         Bit(h.normals, kFlagNormals) | Bit(h.root, kFlagRoot) | Bit(h.ack, kFlagAck);
}

template <typename Joints, typename WriteJoint>
void WriteJoints(Writer& w, const Joints& joints, WriteJoint write_joint) {
  const std::size_t count = std::min<std::size_t>(joints.size(), 0xFFFF);
  w.U16(static_cast<std::uint16_t>(count));
  for (std::size_t i = 0; i < count; ++i) write_joint(joints[i]);
}

// Writes the payload of `message`; returns the header's flags byte.
std::uint8_t WritePayload(Writer& w, const Message& message) {
  struct Visitor {
    Writer& w;
    std::uint8_t operator()(const Hello& m) {
      w.U16(m.protocol_version);
      w.U8(m.roles);
      w.U32(m.capabilities);
      w.Str(m.token);
      w.Str(m.client_name);
      return 0;
    }
    std::uint8_t operator()(const Welcome& m) {
      w.U16(m.protocol_version);
      w.U8(m.roles);
      w.U64(m.session_id);
      w.U32(m.capabilities);
      w.U64(m.server_time_us);
      return 0;
    }
    std::uint8_t operator()(const Error& m) {
      w.U16(static_cast<std::uint16_t>(m.code));
      w.U8(m.related_type);
      w.U32(m.stream_id);
      w.Str(TruncateUtf8(m.text, kMaxErrorTextBytes));
      return Bit(m.closing, kFlagErrorClosing);
    }
    std::uint8_t operator()(const Ping& m) {
      w.U64(m.send_us);
      return 0;
    }
    std::uint8_t operator()(const Pong& m) {
      w.U64(m.ping_send_us);
      w.U64(m.receive_us);
      w.U64(m.send_us);
      return 0;
    }
    std::uint8_t operator()(const StatusReport& m) {
      w.Text(m.text);
      return 0;
    }
    std::uint8_t operator()(const StreamList& m) {
      const std::size_t count = std::min<std::size_t>(m.streams.size(), 0xFFFF);
      w.U16(static_cast<std::uint16_t>(count));
      for (std::size_t i = 0; i < count; ++i) WriteStreamInfo(w, m.streams[i]);
      return 0;
    }
    std::uint8_t operator()(const StreamAdvertise& m) {
      WriteStreamInfo(w, m.stream);
      return 0;
    }
    std::uint8_t operator()(const StreamRemoved& m) {
      w.U32(m.stream_id);
      return 0;
    }
    std::uint8_t operator()(const Subscribe& m) {
      w.U32(m.stream_id);
      w.Str(m.stream_name);
      w.U8(m.lod);
      if (m.options != 0) w.U32(m.options);
      return Bit(m.want_stretch, kFlagWantStretch) | Bit(m.want_normals, kFlagWantNormals) |
             Bit(m.auto_lod, kFlagAutoLod) | Bit(m.options != 0, kFlagOptions);
    }
    std::uint8_t operator()(const Unsubscribe& m) {
      w.U32(m.stream_id);
      return 0;
    }
    std::uint8_t operator()(const KeyframeRequest& m) {
      w.U32(m.stream_id);
      return 0;
    }
    std::uint8_t operator()(const Frame& m) {
      WriteFrameFields(w, m.header);
      w.Bytes(m.payload.data(), m.payload.size());
      return FrameFlags(m.header);
    }
    std::uint8_t operator()(const FrameAck& m) {
      w.U32(m.stream_id);
      w.U64(m.sequence);
      w.U8(m.lod);
      w.U32(m.bytes);
      w.U32(m.decode_us);
      w.U64(m.send_us);
      if (m.frames == 0) return 0;
      w.U16(m.frames);
      return kFlagCounted;
    }
    std::uint8_t operator()(const PlaybackControl& m) {
      w.U32(m.stream_id);
      w.U8(static_cast<std::uint8_t>(m.action));
      w.F64(m.value);
      return 0;
    }
    std::uint8_t operator()(const PlaybackState& m) {
      w.U32(m.stream_id);
      w.F64(m.speed);
      w.F64(m.position_s);
      w.F64(m.duration_s);
      return Bit(m.playing, kFlagPlaying) | Bit(m.loop, kFlagLoop);
    }
    std::uint8_t operator()(const RecordControl& m) {
      w.U32(m.stream_id);
      w.U8(static_cast<std::uint8_t>(m.action));
      w.Str(m.name);
      return 0;
    }
    std::uint8_t operator()(const PublishSample& m) {
      w.U32(m.stream_id);
      w.Str(m.stream_name);
      w.U8(static_cast<std::uint8_t>(FormatOf(m.body)));
      w.U64(m.capture_us);
      std::uint8_t flags = 0;
      if (const auto* json = std::get_if<SampleJson>(&m.body)) w.Text(json->text);
      if (const auto* leap = std::get_if<SampleLeap>(&m.body)) w.Text(leap->text);
      if (const auto* angles = std::get_if<SampleAngles>(&m.body)) {
        WriteJoints(w, angles->joints, [this](const JointAngles& j) {
          w.U16(j.index);
          for (float a : j.angles_rad) w.F32(a);
        });
        if (angles->root) {
          for (float p : angles->root->position_m) w.F32(p);
          for (float q : angles->root->rotation) w.F32(q);
          flags = kFlagHasRoot;
        }
      }
      if (const auto* poses = std::get_if<SampleJointPoses>(&m.body)) {
        WriteJoints(w, poses->joints, [this](const JointPose& j) {
          w.U16(j.index);
          for (float p : j.position_m) w.F32(p);
          for (float q : j.orientation) w.F32(q);
        });
      }
      return flags;
    }
  };
  return std::visit(Visitor{w}, message);
}

void WriteHeader(std::uint8_t* p, MessageType type, std::uint8_t flags,
                 std::uint32_t payload_length) {
  p[0] = kMagic;
  p[1] = kHeaderVersion;
  p[2] = static_cast<std::uint8_t>(type);
  p[3] = flags;
  StoreLe(payload_length, p + 4);
}

}  // namespace

std::size_t MessageSizeLimit(std::uint8_t type) {
  return type == static_cast<std::uint8_t>(MessageType::kFrame) ? kMaxFrameMessageBytes
                                                                : kMaxControlMessageBytes;
}

StatusOr<Header> DecodeHeader(std::span<const std::uint8_t> bytes, std::size_t max_message_bytes,
                              ErrorCode* error) {
  return CheckHeader(bytes, max_message_bytes, error);
}

StatusOr<Message> DecodeMessage(std::span<const std::uint8_t> bytes, ErrorCode* error) {
  HANDCAST_ASSIGN_OR_RETURN(const Header header, CheckHeader(bytes, kMaxFrameMessageBytes, error));
  HANDCAST_RETURN_IF_ERROR(CheckEnvelope(header, bytes.size(), error));
  const auto type = static_cast<MessageType>(header.type);
  Reader r(bytes.subspan(kHeaderBytes), type);
  Message message = ReadPayload(r, type, header.flags);
  r.End();
  if (r.failed()) return Fail(r.code(), r.message(), error);
  if (error != nullptr) *error = ErrorCode::kNone;
  return message;
}

StatusOr<FrameView> DecodeFrameView(std::span<const std::uint8_t> bytes, ErrorCode* error) {
  HANDCAST_ASSIGN_OR_RETURN(const Header header, CheckHeader(bytes, kMaxFrameMessageBytes, error));
  HANDCAST_RETURN_IF_ERROR(CheckEnvelope(header, bytes.size(), error));
  if (header.type != static_cast<std::uint8_t>(MessageType::kFrame))
    return Fail(ErrorCode::kMalformed, "expected FRAME, got " + TypeLabel(header.type), error);
  Reader r(bytes.subspan(kHeaderBytes), MessageType::kFrame);
  FrameView view;
  view.header = ReadFrameHeader(r, header.flags);
  view.payload = r.Rest();
  CheckFrameRoot(r, view.header, view.payload);
  if (r.failed()) return Fail(r.code(), r.message(), error);
  if (error != nullptr) *error = ErrorCode::kNone;
  return view;
}

void EncodeMessage(const Message& message, std::vector<std::uint8_t>& out) {
  const std::size_t start = out.size();
  out.resize(start + kHeaderBytes);
  Writer w(out);
  const std::uint8_t flags = WritePayload(w, message);
  const std::size_t payload_length = out.size() - start - kHeaderBytes;
  assert(payload_length <= 0xFFFFFFFFu);
  WriteHeader(out.data() + start, TypeOf(message), flags,
              static_cast<std::uint32_t>(payload_length));
}

void EncodeFrameHeader(const FrameHeader& header, std::size_t payload_size,
                       std::span<std::uint8_t, kFrameHeaderBytes> out) {
  assert(payload_size <= kMaxFramePayloadBytes);
  std::uint8_t* p = out.data();
  WriteHeader(p, MessageType::kFrame, FrameFlags(header),
              static_cast<std::uint32_t>(kFrameHeaderBytes - kHeaderBytes + payload_size));
  // Offsets from PROTOCOL.md's FRAME table.
  StoreLe(header.stream_id, p + 8);
  StoreLe(header.sequence, p + 12);
  p[20] = header.lod;
  StoreLe(header.capture_us, p + 21);
  StoreLe(header.receipt_us, p + 29);
  StoreLe(header.encode_done_us, p + 37);
  SetFrameViewerFields(out, header.dropped_since_last, header.send_us, header.ack);
}

void SetFrameViewerFields(std::span<std::uint8_t, kFrameHeaderBytes> header,
                          std::uint32_t dropped_since_last, std::uint64_t send_us, bool ack) {
  header[3] = static_cast<std::uint8_t>(ack ? header[3] | kFlagAck : header[3] & ~kFlagAck);
  StoreLe(dropped_since_last, header.data() + kFrameDroppedOffset);
  StoreLe(send_us, header.data() + kFrameSendOffset);
}

void EncodeFrameHeader(const FrameHeader& header, std::size_t payload_size,
                       std::vector<std::uint8_t>& out) {
  const std::size_t start = out.size();
  out.resize(start + kFrameHeaderBytes);
  EncodeFrameHeader(
      header, payload_size,
      std::span<std::uint8_t, kFrameHeaderBytes>(out.data() + start, kFrameHeaderBytes));
}

}  // namespace handcast::protocol
