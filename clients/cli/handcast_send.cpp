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
  if (a.format != "json" && a.format != "leap" && a.from_stdin)
    return fail(InvalidArgument("--stdin sends json or leap lines"));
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
  std::string failure;
  bool welcomed = false, closed = false;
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
        } else if (auto* e = std::get_if<protocol::Error>(&*m)) {
          std::fprintf(stderr, "handcast-send: server: %s\n", e->text.c_str());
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
  hello.capabilities = 0;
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
  long sent = 0;
  if (a.from_stdin) {
    for (std::string line; std::getline(std::cin, line) && failure.empty();) {
      if (line.empty()) continue;
      if (a.format == "leap")
        publish(protocol::SampleLeap{line});
      else
        publish(protocol::SampleJson{line});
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
  // Let the last writes go out.
  for (int i = 0; i < 100 && t->pending_writes() > 0 && failure.empty(); ++i) {
    io.restart();
    io.run_for(std::chrono::milliseconds(10));
  }
  t->Close();
  io.restart();
  io.run_for(std::chrono::milliseconds(100));
  std::printf("handcast-send: %ld samples sent to '%s'\n", sent, a.stream.c_str());
  if (!failure.empty() && !closed) {
    std::fprintf(stderr, "handcast-send: %s\n", failure.c_str());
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
  g->add_flag("--stdin", a.from_stdin, "canonical samples, one per line, from standard input");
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
