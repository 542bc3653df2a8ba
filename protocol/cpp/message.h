// The messages of the handcast wire protocol v1, as C++ values. protocol/PROTOCOL.md is
// normative: this header mirrors its tables (type codes, flags, field order, limits), and the
// field names are the spec's, so `Frame::header.capture_us` is the FRAME field capture_us.
//
// Units are in the names: *_us microseconds since the Unix epoch (system clock of the machine
// that wrote it), *_s seconds, *_m metres, *_rad radians. Quaternions are (x, y, z, w).
// Nothing here knows geometry or sockets: the protocol sits beside the geometry, and the stream
// module ties the two.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace handcast::protocol {

// --- Constants (PROTOCOL.md sections 2, 10, 11) ------------------------------------------
inline constexpr std::uint8_t kMagic = 0xC8;
inline constexpr std::uint8_t kHeaderVersion = 1;  // the layout version, the "v1" below
inline constexpr char kWebSocketSubprotocol[] = "handcast.v1";
inline constexpr char kWebSocketPath[] = "/ws";
// HELLO.protocol_version: the versions of the message set this code speaks.
inline constexpr std::uint16_t kMinProtocolVersion = 1;
inline constexpr std::uint16_t kMaxProtocolVersion = 1;

inline constexpr std::size_t kHeaderBytes = 8;
inline constexpr std::size_t kFrameHeaderBytes = 57;  // message header + FRAME's fixed fields
// FRAME's per-viewer fields, the last 12 header bytes; bytes [0, 45) are the same for every
// viewer of one encoded frame.
inline constexpr std::size_t kFrameDroppedOffset = 45;  // u32 dropped_since_last
inline constexpr std::size_t kFrameSendOffset = 49;     // u64 send_us
// Whole messages, header included.
inline constexpr std::size_t kMaxFrameMessageBytes = std::size_t{4} << 20;
inline constexpr std::size_t kMaxControlMessageBytes = std::size_t{64} << 10;
inline constexpr std::size_t kMaxFramePayloadBytes = kMaxFrameMessageBytes - kFrameHeaderBytes;

inline constexpr std::size_t kMaxNameBytes = 128;  // stream, rig, client and recording names
inline constexpr std::size_t kMaxTokenBytes = 1024;
inline constexpr std::size_t kMaxErrorTextBytes = 4096;
inline constexpr std::size_t kMaxLods = 8;
// The stream record's grid (section 5): the ranges server/codec accepts.
inline constexpr int kMinPositionBits = 8, kMaxPositionBits = 24;
inline constexpr int kMinCompressionBits = 4, kMaxCompressionBits = 16;
inline constexpr std::size_t kMaxSampleJoints = 256;

enum class MessageType : std::uint8_t {
  kHello = 0x01,
  kWelcome = 0x02,
  kError = 0x03,
  kPing = 0x04,
  kPong = 0x05,
  kStatus = 0x06,
  kStreamList = 0x10,
  kStreamAdvertise = 0x11,
  kStreamRemoved = 0x12,
  kSubscribe = 0x20,
  kUnsubscribe = 0x21,
  kKeyframeRequest = 0x22,
  kFrame = 0x23,
  kFrameAck = 0x24,
  kPlaybackControl = 0x30,
  kPlaybackState = 0x31,
  kRecordControl = 0x32,
  kPublishSample = 0x40,
};

// PROTOCOL.md section 9. A receiver treats a code it does not know as kInternal; the codec
// keeps any u16 (static_cast is fine for values outside the list).
enum class ErrorCode : std::uint16_t {
  kNone = 0,  // not on the wire: "no error"
  kMalformed = 1,
  kUnsupportedVersion = 2,
  kNotAuthenticated = 3,
  kUnknownStream = 4,
  kBadSample = 5,
  kRateLimited = 6,
  kTooLarge = 7,
  kPublisherExists = 8,
  kForbidden = 9,
  kSlowConsumer = 10,
  kInternal = 11,
  kUnexpectedMessage = 12,
  kInvalidArgument = 13,
  kTimeout = 14,
  kShuttingDown = 15,
  kTooManyConnections = 16,
};
// The highest code: tables indexed by code (counters) are sized from it.
inline constexpr ErrorCode kLastErrorCode = ErrorCode::kTooManyConnections;

// HELLO / WELCOME roles (a bit mask).
inline constexpr std::uint8_t kRoleViewer = 0x01;
inline constexpr std::uint8_t kRolePublisher = 0x02;
inline constexpr std::uint8_t kRoleController = 0x04;
inline constexpr std::uint8_t kAllRoles = kRoleViewer | kRolePublisher | kRoleController;

// Capabilities (one bit space for both directions; unknown bits are kept and ignored).
inline constexpr std::uint32_t kCapDeltaFrames = 1u << 0;
inline constexpr std::uint32_t kCapStretch = 1u << 1;
inline constexpr std::uint32_t kCapNormals = 1u << 2;
inline constexpr std::uint32_t kCapStatus = 1u << 3;
inline constexpr std::uint32_t kCapSamplesJson = 1u << 4;
inline constexpr std::uint32_t kCapSamplesAngles = 1u << 5;
inline constexpr std::uint32_t kCapSamplesJointPoses = 1u << 6;
inline constexpr std::uint32_t kCapSamplesLeap = 1u << 7;
inline constexpr std::uint32_t kCapPlaybackControl = 1u << 8;
inline constexpr std::uint32_t kCapRecording = 1u << 9;
inline constexpr std::uint32_t kCapFrameAck = 1u << 10;  // FRAME_ACK flow control (section 7)
inline constexpr std::uint32_t kCapAutoLod = 1u << 11;   // SUBSCRIBE.auto_lod (section 7)
// FRAMEs with flag `root`: the payload starts with the hand's root transform (section 5, FRAME).
inline constexpr std::uint32_t kCapRootFrames = 1u << 12;
// Sparse acknowledgements (section 7, flow control): the client acknowledges the FRAMEs with flag
// `ack` (and may others), with FRAME_ACK flag `counted`.
inline constexpr std::uint32_t kCapSparseAcks = 1u << 13;
// Meshopt updates (section 5, FRAME): the FRAMEs without the keyframe flag carry meshopt
// updates instead of the stream record's delta_format.
inline constexpr std::uint32_t kCapMeshoptUpdates = 1u << 14;

// Subscription options (PROTOCOL.md section 5, SUBSCRIBE): named booleans, one bit each, every
// one turning something of the default off. A stream record's `options` says which its stream
// offers; a SUBSCRIBE's, which variant of the stream the client watches (0: the default). The
// codecs keep any bits; the server refuses a bit it does not know or the stream does not offer.
inline constexpr std::uint32_t kOptionNoWrinkles = 1u << 0;  // the mesh without wrinkles
inline constexpr std::uint32_t kKnownOptions = kOptionNoWrinkles;
struct NamedOption {
  std::uint32_t bit;
  const char* name;
};
inline constexpr NamedOption kOptionNames[] = {{kOptionNoWrinkles, "no_wrinkles"}};
// The names of the bits of `options` ("no_wrinkles, 0x4"), for error texts.
std::string OptionNames(std::uint32_t options);

// FRAME flag `root`: the first kFrameRootBytes of the payload are f32 x3 position_m, f32 x4
// rotation (x, y, z, w); the Draco bytes follow, positions and normals in the root's frame.
inline constexpr std::size_t kFrameRootBytes = 7 * 4;

enum class StreamKind : std::uint8_t { kLive = 1, kReplay = 2 };
enum class StreamState : std::uint8_t {
  kPlaying = 1,
  kPaused = 2,
  kPublisherGone = 3,  // live: holding the last pose
  kEnded = 4,          // replay at its end, not looping
  kWaiting = 5,        // live: no publisher yet
};
enum class PlaybackAction : std::uint8_t {
  kPlay = 1,
  kPause = 2,
  kSeek = 3,
  kSpeed = 4,
  kLoop = 5
};
enum class RecordAction : std::uint8_t { kStart = 1, kStop = 2 };
// The payload of FRAMEs that are not keyframes (server/codec/frame_codec.h defines them).
enum class DeltaFormat : std::uint8_t { kPositions = 1, kFromPrevious = 2, kFromKeyframe = 3 };
enum class SampleFormat : std::uint8_t { kJson = 1, kAngles = 2, kJointPoses = 3, kLeap = 4 };

// --- Messages (PROTOCOL.md section 5) -----------------------------------------------------
struct Hello {
  std::uint16_t protocol_version = kMaxProtocolVersion;
  std::uint8_t roles = kRoleViewer;
  std::uint32_t capabilities = 0;
  std::string token;        // <= kMaxTokenBytes; empty: none
  std::string client_name;  // <= kMaxNameBytes
  bool operator==(const Hello&) const = default;
};

struct Welcome {
  std::uint16_t protocol_version = kMaxProtocolVersion;
  std::uint8_t roles = kRoleViewer;  // granted
  std::uint64_t session_id = 0;
  std::uint32_t capabilities = 0;
  std::uint64_t server_time_us = 0;
  bool operator==(const Welcome&) const = default;
};

struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::uint8_t related_type =
      0;                        // type byte of the message that caused it (maybe unknown); 0: none
  std::uint32_t stream_id = 0;  // 0: none
  std::string text;             // for a person; the encoder truncates it to kMaxErrorTextBytes
  bool closing = false;         // the sender closes the connection after this message
  bool operator==(const Error&) const = default;
};

struct Ping {
  std::uint64_t send_us = 0;
  bool operator==(const Ping&) const = default;
};

struct Pong {
  std::uint64_t ping_send_us = 0;  // copied from the PING
  std::uint64_t receive_us = 0;    // answerer's clock
  std::uint64_t send_us = 0;       // answerer's clock
  bool operator==(const Pong&) const = default;
};

struct StatusReport {  // STATUS
  std::string text;    // a JSON object, informative
  bool operator==(const StatusReport&) const = default;
};

struct StreamInfo {             // the stream record of STREAM_LIST and STREAM_ADVERTISE
  std::uint32_t stream_id = 0;  // != 0
  std::string name;             // 1..kMaxNameBytes
  std::string rig;              // <= kMaxNameBytes
  StreamKind kind = StreamKind::kLive;
  StreamState state = StreamState::kWaiting;
  bool has_stretch = false;
  bool publisher_present = false;
  bool recording = false;
  std::vector<std::uint32_t> vertex_counts;  // per level of detail, 1..kMaxLods entries
  // The stream's quantisation grid (PROTOCOL.md section 5, "the grid"), the same at every level
  // of detail: a position is q = round((p - origin) / step) per axis, step = range / (2^bits - 1).
  std::array<float, 3> grid_origin_m{0.0f, 0.0f, 0.0f};  // finite
  float grid_range_m = 1.0f;                             // finite, > 0
  std::uint8_t position_bits = 14;                       // kMinPositionBits..kMaxPositionBits
  std::uint8_t compression_bits = 8;                     // kMinCompressionBits..kMaxCompressionBits
  DeltaFormat delta_format = DeltaFormat::kPositions;
  bool root_frames = false;  // flags bit 3: every FRAME has flag `root` (kCapRootFrames needed)
  // The subscription options the stream offers (kOption*); flags bit 4 says the field is there
  // (it then is != 0).
  std::uint32_t options = 0;
  bool operator==(const StreamInfo&) const = default;
};

struct StreamList {
  std::vector<StreamInfo> streams;  // from a client: empty, "send me a fresh list"
  bool operator==(const StreamList&) const = default;
};

struct StreamAdvertise {
  StreamInfo stream;
  bool operator==(const StreamAdvertise&) const = default;
};

struct StreamRemoved {
  std::uint32_t stream_id = 0;
  bool operator==(const StreamRemoved&) const = default;
};

// Stream refs (SUBSCRIBE, PUBLISH_SAMPLE): exactly one of stream_id != 0 and a non-empty
// stream_name.
struct Subscribe {
  std::uint32_t stream_id = 0;
  std::string stream_name;
  std::uint8_t lod = 0;  // with auto_lod: the highest level accepted (255: no limit)
  bool want_stretch = false;
  bool want_normals = false;
  bool auto_lod = false;  // the server chooses the level, up to `lod` (needs kCapFrameAck)
  // The variant (kOption*; 0: the stream's default). Flag bit 3 says the field is there (!= 0).
  std::uint32_t options = 0;
  bool operator==(const Subscribe&) const = default;
};

struct Unsubscribe {
  std::uint32_t stream_id = 0;
  bool operator==(const Unsubscribe&) const = default;
};

struct KeyframeRequest {
  std::uint32_t stream_id = 0;
  bool operator==(const KeyframeRequest&) const = default;
};

// FRAME's fixed fields: the 57 bytes in front of the Draco payload. All times server clock.
struct FrameHeader {
  std::uint32_t stream_id = 0;  // != 0
  std::uint64_t sequence = 0;   // per stream, +1 per tick; equal at every lod
  std::uint8_t lod = 0;
  bool keyframe = false;  // payload is a Draco mesh (else per-frame data in its vertex order)
  bool stretch = false;   // payload carries the stretch map
  bool normals = false;   // payload carries normals
  std::uint64_t capture_us = 0;
  std::uint64_t receipt_us = 0;
  std::uint64_t encode_done_us = 0;
  // Per viewer (the last 12 header bytes):
  std::uint32_t dropped_since_last = 0;
  std::uint64_t send_us = 0;
  // Flag bit 3 (after the fields above so that their aggregate order stays): the payload starts
  // with the root transform (kFrameRootBytes).
  bool root = false;
  // Flag bit 4, per viewer (set at send time, only to clients granted kCapSparseAcks): the server
  // asks for a FRAME_ACK of this FRAME (section 7, flow control).
  bool ack = false;
  bool operator==(const FrameHeader&) const = default;
};

struct Frame {
  FrameHeader header;
  std::vector<std::uint8_t> payload;  // <= kMaxFramePayloadBytes
  bool operator==(const Frame&) const = default;
};

// FRAME_ACK (client -> server, with kCapFrameAck): the viewer has finished with the FRAME of
// this stream with this sequence (and so with every earlier one). 29 payload bytes; 31 with flag
// `counted` (frames != 0), from a client granted kCapSparseAcks.
struct FrameAck {
  std::uint32_t stream_id = 0;  // != 0
  std::uint64_t sequence = 0;   // != 0
  std::uint8_t lod = 0;         // that FRAME's lod, < kMaxLods
  std::uint32_t bytes = 0;      // that FRAME message's size as received (header included)
  std::uint32_t decode_us = 0;  // from the FRAME's arrival to its mesh decoded; 0: not measured
  std::uint64_t send_us = 0;    // the FRAME's send_us, echoed (server clock); 0: unknown
  // Flag `counted`: the FRAMEs of this stream received since the previous FRAME_ACK of the
  // subscription, this one included (>= 1). 0: not given (no flag; one frame).
  std::uint16_t frames = 0;
  bool operator==(const FrameAck&) const = default;
};

struct PlaybackControl {
  std::uint32_t stream_id = 0;
  PlaybackAction action = PlaybackAction::kPlay;
  double value = 0.0;  // seek: position_s; speed: factor; loop: 1 or 0; else ignored. Finite.
  bool operator==(const PlaybackControl&) const = default;
};

struct PlaybackState {
  std::uint32_t stream_id = 0;
  bool playing = false;
  bool loop = false;
  double speed = 1.0;
  double position_s = 0.0;
  double duration_s = 0.0;
  bool operator==(const PlaybackState&) const = default;
};

struct RecordControl {
  std::uint32_t stream_id = 0;
  RecordAction action = RecordAction::kStart;
  std::string name;  // file name hint, <= kMaxNameBytes; empty: the server picks
  bool operator==(const RecordControl&) const = default;
};

// PUBLISH_SAMPLE bodies.
struct SampleJson {  // the canonical sample of server/pose/joint_sample.h, as text
  std::string text;
  bool operator==(const SampleJson&) const = default;
};

struct JointAngles {
  std::uint16_t index = 0;  // the joint's place in the stream rig's skeleton (/api/streams order)
  std::array<float, 3> angles_rad{};  // flex, abduction, twist about the bind-local axes
  bool operator==(const JointAngles&) const = default;
};

struct RootPose {
  std::array<float, 3> position_m{};
  std::array<float, 4> rotation{0.0f, 0.0f, 0.0f, 1.0f};  // x, y, z, w
  bool operator==(const RootPose&) const = default;
};

struct SampleAngles {
  std::vector<JointAngles> joints;  // <= kMaxSampleJoints
  std::optional<RootPose> root;     // a rigid motion of the whole rig on top of its bind placement
  bool operator==(const SampleAngles&) const = default;
};

struct JointPose {
  std::uint16_t index = 0;            // WebXR XRHand joint order (wrist 0 .. pinky-finger-tip 24)
  std::array<float, 3> position_m{};  // publisher's reference space
  std::array<float, 4> orientation{0.0f, 0.0f, 0.0f, 1.0f};  // x, y, z, w
  bool operator==(const JointPose&) const = default;
};

struct SampleJointPoses {
  std::vector<JointPose> joints;  // <= kMaxSampleJoints
  bool operator==(const SampleJointPoses&) const = default;
};

struct SampleLeap {  // one Leap Motion WebSocket v6 frame, as text
  std::string text;
  bool operator==(const SampleLeap&) const = default;
};

// The variant index order is the SampleFormat order (kJson = index 0 + 1, ...).
using SampleBody = std::variant<SampleJson, SampleAngles, SampleJointPoses, SampleLeap>;

struct PublishSample {
  std::uint32_t stream_id = 0;
  std::string stream_name;
  std::uint64_t capture_us = 0;  // publisher's clock; 0: unknown
  SampleBody body;
  bool operator==(const PublishSample&) const = default;
};

using Message =
    std::variant<Hello, Welcome, Error, Ping, Pong, StatusReport, StreamList, StreamAdvertise,
                 StreamRemoved, Subscribe, Unsubscribe, KeyframeRequest, Frame, PlaybackControl,
                 PlaybackState, RecordControl, PublishSample, FrameAck>;

MessageType TypeOf(const Message& message);
SampleFormat FormatOf(const SampleBody& body);

// Names as in PROTOCOL.md: "FRAME", "malformed", "replay", "seek", "joint_poses". Unknown values
// give nullptr (type, format, enums) or "unknown" (error codes: any u16 may arrive).
const char* MessageTypeName(MessageType type);
bool IsKnownMessageType(std::uint8_t type);
const char* ErrorCodeName(ErrorCode code);
const char* StreamKindName(StreamKind kind);
const char* StreamStateName(StreamState state);
const char* DeltaFormatName(DeltaFormat format);
const char* PlaybackActionName(PlaybackAction action);
const char* RecordActionName(RecordAction action);
const char* SampleFormatName(SampleFormat format);

// Whether the peer closes after this error when it sends it (PROTOCOL.md section 9; `internal`
// and payload-level `malformed` are the sender's choice and report false here).
bool ErrorClosesConnection(ErrorCode code);
// The WebSocket close code that follows a closing ERROR (section 6).
std::uint16_t WebSocketCloseCode(ErrorCode code);

}  // namespace handcast::protocol
