// handcast-send: publishes joint samples to a live stream, with their original timing.
//
//   handcast-send --url URL --stream NAME (--log FILE | --leap FILE.json.lz | --stdin)
//                 [--format json|angles|joint_poses|leap] [--rate X] [--loop] [--token T]
//                 [--rig RIG]
//
// --log: a handcast log (JSON Lines: a header, then one canonical sample per line, t in
// seconds). --leap: a LeapJS Playback recording, converted to joint angles for --rig (default
// the WebXR right hand). --stdin: one sample per line, sent as it arrives (canonical JSON, or a
// Leap v6 frame with --format leap). --rate scales the timing (2 = twice as fast).
// --format, the PUBLISH_SAMPLE format (PROTOCOL.md §5): json (default; the canonical sample),
// angles (the compact binary form, joint indices of --rig), joint_poses (the WebXR joint poses of
// --rig in each sample's pose, as a headset would send them), leap (--leap or --stdin only: the
// recording's frames as Leap v6 JSON, as the Leap service sends them; the server converts them).
// --stdin --format joint_poses: one headset sample per line, as JSON
//   {"t": s, "joints": [{"index": 0..24, "position_m": [x, y, z], "orientation": [x, y, z, w]},
//   ...]}
// (the WebXR XRHand order and reference space, as XRFrame.fillPoses gives them).
// At the end it asks the server for a PONG (the session answers in order, so every refusal of a
// sample comes before it): a refused or dropped sample prints the server's error and the exit
// status is 1. The server's STATUS warnings (clamped angles, clamped vertices) go to stderr.
#include <CLI/CLI.hpp>
#include <boost/asio.hpp>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>
#include <utility>

#include "client_transport.h"
#include "pose/joint_poses.h"
#include "pose/joint_sample.h"
#include "protocol/cpp/codec.h"
#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "source/sample_log.h"

namespace handcast {
namespace {

std::uint64_t Now() { return ClientNowMicros(); }
std::vector<std::uint8_t> Encode(const protocol::Message& m) { return EncodeClientMessage(m); }

// One --stdin line of --format joint_poses: {"t", "joints": [{"index", "position_m",
// "orientation"}]} (the server checks the values; this checks the shape, naming the field).
StatusOr<protocol::SampleJointPoses> JointPosesLine(const std::string& line) {
  const auto j = nlohmann::json::parse(line, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return InvalidArgument("not a JSON object");
  if (!j.contains("joints") || !j["joints"].is_array())
    return InvalidArgument("joints: expected an array of {index, position_m, orientation}");
  protocol::SampleJointPoses body;
  for (std::size_t i = 0; i < j["joints"].size(); ++i) {
    const auto& e = j["joints"][i];
    const std::string f = "joints[" + std::to_string(i) + "]";
    if (!e.is_object() || !e.contains("index") || !e["index"].is_number_unsigned() ||
        e["index"].get<std::uint64_t>() > 0xFFFF)
      return InvalidArgument(f + ".index: expected an integer 0..24");
    protocol::JointPose p;
    p.index = static_cast<std::uint16_t>(e["index"].get<std::uint64_t>());
    auto numbers = [&](const char* key, std::size_t n, float* out) -> Status {
      if (!e.contains(key) || !e[key].is_array() || e[key].size() != n)
        return InvalidArgument(f + "." + key + ": expected " + std::to_string(n) + " numbers");
      for (std::size_t k = 0; k < n; ++k) {
        if (!e[key][k].is_number())
          return InvalidArgument(f + "." + key + "[" + std::to_string(k) + "]: not a number");
        out[k] = e[key][k].get<float>();
      }
      return Status::Ok();
    };
    HANDCAST_RETURN_IF_ERROR(numbers("position_m", 3, p.position_m.data()));
    HANDCAST_RETURN_IF_ERROR(numbers("orientation", 4, p.orientation.data()));
    body.joints.push_back(p);
  }
  return body;
}

struct Args {
  std::string url, stream, log, leap, token, rig, format = "json";
  std::string ca;  // --ca: the CA file a wss:// or tls:// server is checked against
  bool from_stdin = false, loop = false;
  double rate = 1.0;
};

int Run(const Args& a) {
  auto url = ParseClientUrl(a.url);
  if (!url.ok()) {
    std::fprintf(stderr, "handcast-send: %s\n", url.status().message().c_str());
    return 2;
  }
  url->ca_file = a.ca;
  // The samples, as PUBLISH_SAMPLE bodies with their times.
  std::vector<std::pair<double, protocol::SampleBody>> samples;
  auto fail = [](const Status& st) {
    std::fprintf(stderr, "handcast-send: %s\n", st.ToString().c_str());
    return 2;
  };
  if (a.format == "leap" && !a.log.empty())
    return fail(InvalidArgument("--format leap needs --leap or --stdin"));
  if (a.format == "angles" && a.from_stdin)
    return fail(InvalidArgument("--stdin sends json, joint_poses or leap lines"));
  if (a.format == "leap" && !a.leap.empty()) {
    auto frames = LoadLeapFrameObjects(a.leap);
    if (!frames.ok()) return fail(frames.status());
    for (std::size_t i = 0; i < frames->objects.size(); ++i)
      samples.emplace_back(frames->recording.frames[i].t_s,
                           protocol::SampleLeap{frames->objects[i].dump()});
  } else if (!a.log.empty() || !a.leap.empty()) {
    auto rig = LoadRig(a.rig);
    if (!rig.ok()) return fail(rig.status());
    std::vector<JointSample> js;
    if (!a.log.empty()) {
      auto log = ReadSampleLog(a.log, rig->rig);
      if (!log.ok()) return fail(log.status());
      js = std::move(log->samples);
    } else {
      auto conv = ConvertLeapRecording(a.leap, rig->rig);
      if (!conv.ok()) return fail(conv.status());
      js = std::move(conv).value();
    }
    for (const auto& s : js) {
      if (a.format == "json") {
        samples.emplace_back(s.t_s,
                             protocol::SampleJson{JointSampleToJson(s, rig->rig.skeleton).dump()});
      } else if (a.format == "angles") {
        protocol::SampleAngles body;
        for (std::size_t j = 0; j < s.angles_rad.size(); ++j)
          body.joints.push_back({static_cast<std::uint16_t>(j),
                                 {s.angles_rad[j].x, s.angles_rad[j].y, s.angles_rad[j].z}});
        const glm::quat& q = s.root_rotation;
        body.root = protocol::RootPose{
            {s.root_position_m.x, s.root_position_m.y, s.root_position_m.z}, {q.x, q.y, q.z, q.w}};
        samples.emplace_back(s.t_s, std::move(body));
      } else {
        auto poses = WebXrJointPosesOf(rig->rig, s);
        if (!poses.ok()) return fail(poses.status());
        protocol::SampleJointPoses body;
        for (const auto& p : *poses)
          body.joints.push_back(
              {static_cast<std::uint16_t>(p.index),
               {p.position_m.x, p.position_m.y, p.position_m.z},
               {p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w}});
        samples.emplace_back(s.t_s, std::move(body));
      }
    }
  }
  if (!a.from_stdin && samples.empty()) {
    std::fprintf(stderr, "handcast-send: no samples to send\n");
    return 2;
  }
  boost::asio::io_context io;
  auto transport = ClientTransport::Connect(io, *url, std::chrono::seconds(5));
  if (!transport.ok()) {
    std::fprintf(stderr, "handcast-send: %s\n", transport.status().message().c_str());
    return 1;
  }
  auto t = *transport;
  std::string failure, last_refusal;
  bool welcomed = false, closed = false;
  long refused = 0;
  std::uint64_t ping_sent_us = 0;
  bool ponged = false;
  std::uint32_t stream_id = 0;
  t->Start(
      [&](std::span<const std::uint8_t> bytes) {
        protocol::ErrorCode code;
        if (bytes.size() > 2 &&
            bytes[2] == static_cast<std::uint8_t>(protocol::MessageType::kFrame))
          return;
        auto m = protocol::DecodeMessage(bytes, &code);
        if (!m.ok()) return;
        if (auto* ping = std::get_if<protocol::Ping>(&*m)) {
          t->Send(EncodePongFor(*ping));
        } else if (auto* pong = std::get_if<protocol::Pong>(&*m)) {
          if (ping_sent_us != 0 && pong->ping_send_us == ping_sent_us) ponged = true;
        } else if (auto* st = std::get_if<protocol::StatusReport>(&*m)) {
          auto j = nlohmann::json::parse(st->text, nullptr, false);
          if (j.is_object() && j.value("type", "") == "publisher" && j.contains("warnings"))
            for (const auto& w : j["warnings"])
              if (w.is_string())
                std::fprintf(stderr, "handcast-send: server warns: %s\n",
                             w.get<std::string>().c_str());
        } else if (auto* e = std::get_if<protocol::Error>(&*m)) {
          std::fprintf(stderr, "handcast-send: server: %s\n", e->text.c_str());
          if (e->code == protocol::ErrorCode::kBadSample ||
              e->code == protocol::ErrorCode::kRateLimited ||
              e->code == protocol::ErrorCode::kInvalidArgument) {
            ++refused;
            last_refusal = std::string(protocol::ErrorCodeName(e->code)) + ": " + e->text;
          }
          if (e->closing || e->code == protocol::ErrorCode::kPublisherExists ||
              e->code == protocol::ErrorCode::kUnknownStream ||
              e->code == protocol::ErrorCode::kForbidden) {
            failure = e->text;
            io.stop();
          }
        } else if (std::holds_alternative<protocol::Welcome>(*m)) {
          welcomed = true;
        } else if (auto* list = std::get_if<protocol::StreamList>(&*m)) {
          for (const auto& s : list->streams)
            if (s.name == a.stream) stream_id = s.stream_id;
          if (stream_id == 0) {
            failure = "no stream '" + a.stream + "' on the server";
            io.stop();
          }
        }
      },
      [&](const std::string& why) {
        closed = true;
        if (failure.empty()) failure = why;
        io.stop();
      });
  protocol::Hello hello;
  hello.roles = protocol::kRolePublisher;
  hello.capabilities = protocol::kCapStatus;
  hello.token = a.token;
  hello.client_name = "handcast-send";
  t->Send(Encode(hello));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while ((!welcomed || stream_id == 0) && failure.empty() &&
         std::chrono::steady_clock::now() < deadline) {
    io.restart();
    io.run_for(std::chrono::milliseconds(20));
  }
  if (!failure.empty() || stream_id == 0) {
    std::fprintf(stderr, "handcast-send: %s\n",
                 failure.empty() ? "no answer from the server within 10 s" : failure.c_str());
    return 1;
  }
  auto publish = [&](const protocol::SampleBody& body) {
    protocol::PublishSample p;
    p.stream_id = stream_id;
    p.capture_us = Now();
    p.body = body;
    t->Send(Encode(p));
  };
  long sent = 0, line_number = 0;
  if (a.from_stdin) {
    for (std::string line; std::getline(std::cin, line) && failure.empty();) {
      ++line_number;
      if (line.empty()) continue;
      if (a.format == "leap") {
        publish(protocol::SampleLeap{line});
      } else if (a.format == "joint_poses") {
        auto body = JointPosesLine(line);
        if (!body.ok()) {
          std::fprintf(stderr, "handcast-send: stdin line %ld: %s\n", line_number,
                       body.status().message().c_str());
          return 2;
        }
        publish(*body);
      } else {
        publish(protocol::SampleJson{line});
      }
      ++sent;
      io.restart();
      io.poll();
    }
  } else {
    do {
      const auto start = std::chrono::steady_clock::now();
      const double t0 = samples.front().first;
      for (const auto& [ts, body] : samples) {
        const auto due = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                     std::chrono::duration<double>((ts - t0) / a.rate));
        while (std::chrono::steady_clock::now() < due && failure.empty()) {
          io.restart();
          io.run_until(due);
        }
        if (!failure.empty()) break;
        publish(body);
        ++sent;
      }
    } while (a.loop && failure.empty());
  }
  // The server's answer: a PONG after every sample (the session answers in order), so every
  // refusal has arrived by then.
  if (failure.empty()) {
    ping_sent_us = Now();
    t->Send(Encode(protocol::Ping{ping_sent_us}));
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!ponged && failure.empty() && std::chrono::steady_clock::now() < until) {
      io.restart();
      io.run_for(std::chrono::milliseconds(10));
    }
  }
  t->Close();
  io.restart();
  io.run_for(std::chrono::milliseconds(100));
  std::printf("handcast-send: %ld samples sent to '%s', %ld refused\n", sent, a.stream.c_str(),
              refused);
  if (!failure.empty() && !closed) {
    std::fprintf(stderr, "handcast-send: %s\n", failure.c_str());
    return 1;
  }
  if (refused > 0) {
    std::fprintf(stderr, "handcast-send: the server refused %ld of %ld samples; the last: %s\n",
                 refused, sent, last_refusal.c_str());
    return 1;
  }
  if (!ponged && failure.empty()) {
    std::fprintf(stderr, "handcast-send: no answer from the server within 10 s\n");
    return 1;
  }
  return 0;
}

}  // namespace
}  // namespace handcast

int main(int argc, char** argv) {
  handcast::Args a;
  a.rig = std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json";
  CLI::App app{"handcast-send: publish joint samples to a live handcast stream"};
  app.add_option("--url", a.url, "ws://, wss://, tcp:// or tls://host:port")->required();
  app.add_option("--ca", a.ca,
                 "PEM file of the CA(s) a wss:// or tls:// server's certificate must chain to "
                 "(default: the system's certificate store)");
  app.add_option("--stream", a.stream, "live stream name")->required();
  auto* g = app.add_option_group("source");
  g->add_option("--log", a.log, "a handcast log (JSON Lines)");
  g->add_option("--leap", a.leap, "a LeapJS Playback recording (.json.lz)");
  g->add_flag("--stdin", a.from_stdin,
              "one sample per line from standard input: canonical JSON, or with --format "
              "joint_poses {\"t\", \"joints\": [{\"index\", \"position_m\", \"orientation\"}]}, "
              "or a Leap v6 frame with --format leap");
  g->require_option(1);
  app.add_option("--rate", a.rate, "timing scale (2: twice as fast)")
      ->check(CLI::Range(0.01, 100.0));
  app.add_flag("--loop", a.loop, "start again at the end");
  app.add_option("--token", a.token, "publisher token");
  app.add_option("--rig", a.rig, "rig the samples are for (--log, --leap)");
  app.add_option("--format", a.format,
                 "sample format on the wire: json, angles, joint_poses, leap (--leap/--stdin)")
      ->check(CLI::IsMember({"json", "angles", "joint_poses", "leap"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return handcast::Run(a);
}
