#include "protocol/cpp/message.h"

#include <cstdio>
#include <iterator>
#include <type_traits>

namespace handcast::protocol {

namespace {

// The type of each alternative of Message, in the variant's order.
constexpr MessageType kTypeOfAlternative[] = {
    MessageType::kHello,         MessageType::kWelcome,
    MessageType::kError,         MessageType::kPing,
    MessageType::kPong,          MessageType::kStatus,
    MessageType::kStreamList,    MessageType::kStreamAdvertise,
    MessageType::kStreamRemoved, MessageType::kSubscribe,
    MessageType::kUnsubscribe,   MessageType::kKeyframeRequest,
    MessageType::kFrame,         MessageType::kPlaybackControl,
    MessageType::kPlaybackState, MessageType::kRecordControl,
    MessageType::kPublishSample, MessageType::kFrameAck,
};
static_assert(std::size(kTypeOfAlternative) == std::variant_size_v<Message>);
static_assert(std::is_same_v<std::variant_alternative_t<12, Message>, Frame>);
static_assert(std::is_same_v<std::variant_alternative_t<16, Message>, PublishSample>);
static_assert(std::is_same_v<std::variant_alternative_t<17, Message>, FrameAck>);

}  // namespace

std::string OptionNames(std::uint32_t options) {
  std::string out;
  auto add = [&](const std::string& name) { out += (out.empty() ? "" : ", ") + name; };
  for (const NamedOption& o : kOptionNames)
    if ((options & o.bit) != 0) add(o.name);
  for (int bit = 0; bit < 32; ++bit) {
    const std::uint32_t b = 1u << bit;
    if ((options & b) != 0 && (kKnownOptions & b) == 0) {
      char hex[16];
      std::snprintf(hex, sizeof hex, "0x%x", b);
      add(hex);
    }
  }
  return out;
}

MessageType TypeOf(const Message& message) { return kTypeOfAlternative[message.index()]; }

SampleFormat FormatOf(const SampleBody& body) {
  return static_cast<SampleFormat>(body.index() + 1);
}

const char* MessageTypeName(MessageType type) {
  switch (type) {
    case MessageType::kHello:
      return "HELLO";
    case MessageType::kWelcome:
      return "WELCOME";
    case MessageType::kError:
      return "ERROR";
    case MessageType::kPing:
      return "PING";
    case MessageType::kPong:
      return "PONG";
    case MessageType::kStatus:
      return "STATUS";
    case MessageType::kStreamList:
      return "STREAM_LIST";
    case MessageType::kStreamAdvertise:
      return "STREAM_ADVERTISE";
    case MessageType::kStreamRemoved:
      return "STREAM_REMOVED";
    case MessageType::kSubscribe:
      return "SUBSCRIBE";
    case MessageType::kUnsubscribe:
      return "UNSUBSCRIBE";
    case MessageType::kKeyframeRequest:
      return "KEYFRAME_REQUEST";
    case MessageType::kFrame:
      return "FRAME";
    case MessageType::kFrameAck:
      return "FRAME_ACK";
    case MessageType::kPlaybackControl:
      return "PLAYBACK_CONTROL";
    case MessageType::kPlaybackState:
      return "PLAYBACK_STATE";
    case MessageType::kRecordControl:
      return "RECORD_CONTROL";
    case MessageType::kPublishSample:
      return "PUBLISH_SAMPLE";
  }
  return nullptr;
}

bool IsKnownMessageType(std::uint8_t type) {
  return MessageTypeName(static_cast<MessageType>(type)) != nullptr;
}

const char* ErrorCodeName(ErrorCode code) {
  switch (code) {
    case ErrorCode::kNone:
      return "none";
    case ErrorCode::kMalformed:
      return "malformed";
    case ErrorCode::kUnsupportedVersion:
      return "unsupported_version";
    case ErrorCode::kNotAuthenticated:
      return "not_authenticated";
    case ErrorCode::kUnknownStream:
      return "unknown_stream";
    case ErrorCode::kBadSample:
      return "bad_sample";
    case ErrorCode::kRateLimited:
      return "rate_limited";
    case ErrorCode::kTooLarge:
      return "too_large";
    case ErrorCode::kPublisherExists:
      return "publisher_exists";
    case ErrorCode::kForbidden:
      return "forbidden";
    case ErrorCode::kSlowConsumer:
      return "slow_consumer";
    case ErrorCode::kInternal:
      return "internal";
    case ErrorCode::kUnexpectedMessage:
      return "unexpected_message";
    case ErrorCode::kInvalidArgument:
      return "invalid_argument";
    case ErrorCode::kTimeout:
      return "timeout";
    case ErrorCode::kShuttingDown:
      return "shutting_down";
    case ErrorCode::kTooManyConnections:
      return "too_many_connections";
  }
  return "unknown";
}

const char* StreamKindName(StreamKind kind) {
  switch (kind) {
    case StreamKind::kLive:
      return "live";
    case StreamKind::kReplay:
      return "replay";
  }
  return nullptr;
}

const char* DeltaFormatName(DeltaFormat format) {
  switch (format) {
    case DeltaFormat::kPositions:
      return "positions";
    case DeltaFormat::kFromPrevious:
      return "from_previous";
    case DeltaFormat::kFromKeyframe:
      return "from_keyframe";
  }
  return nullptr;
}

const char* StreamStateName(StreamState state) {
  switch (state) {
    case StreamState::kPlaying:
      return "playing";
    case StreamState::kPaused:
      return "paused";
    case StreamState::kPublisherGone:
      return "publisher_gone";
    case StreamState::kEnded:
      return "ended";
    case StreamState::kWaiting:
      return "waiting";
  }
  return nullptr;
}

const char* PlaybackActionName(PlaybackAction action) {
  switch (action) {
    case PlaybackAction::kPlay:
      return "play";
    case PlaybackAction::kPause:
      return "pause";
    case PlaybackAction::kSeek:
      return "seek";
    case PlaybackAction::kSpeed:
      return "speed";
    case PlaybackAction::kLoop:
      return "loop";
  }
  return nullptr;
}

const char* RecordActionName(RecordAction action) {
  switch (action) {
    case RecordAction::kStart:
      return "start";
    case RecordAction::kStop:
      return "stop";
  }
  return nullptr;
}

const char* SampleFormatName(SampleFormat format) {
  switch (format) {
    case SampleFormat::kJson:
      return "json";
    case SampleFormat::kAngles:
      return "angles";
    case SampleFormat::kJointPoses:
      return "joint_poses";
    case SampleFormat::kLeap:
      return "leap";
  }
  return nullptr;
}

bool ErrorClosesConnection(ErrorCode code) {
  switch (code) {
    case ErrorCode::kUnsupportedVersion:
    case ErrorCode::kNotAuthenticated:
    case ErrorCode::kTooLarge:
    case ErrorCode::kSlowConsumer:
    case ErrorCode::kTimeout:
    case ErrorCode::kShuttingDown:
    case ErrorCode::kTooManyConnections:
      return true;
    default:
      return false;
  }
}

std::uint16_t WebSocketCloseCode(ErrorCode code) {
  switch (code) {
    case ErrorCode::kMalformed:
    case ErrorCode::kUnsupportedVersion:
    case ErrorCode::kUnexpectedMessage:
      return 1002;  // protocol error
    case ErrorCode::kNotAuthenticated:
    case ErrorCode::kForbidden:
    case ErrorCode::kRateLimited:
    case ErrorCode::kSlowConsumer:
      return 1008;  // policy violation
    case ErrorCode::kTooLarge:
      return 1009;  // message too big
    case ErrorCode::kTimeout:
    case ErrorCode::kShuttingDown:
      return 1001;  // going away
    case ErrorCode::kTooManyConnections:
      return 1013;  // try again later
    default:
      return 1011;  // internal error
  }
}

}  // namespace handcast::protocol
