// handcast-view: subscribes to one stream, decodes every frame with Draco, and reports.
//
//   handcast-view --url URL --stream NAME [--frames N] [--seconds S] [--lod L|auto[:MAX]]
//                 [--warmup S] [--dump DIR] [--json SUMMARY.json] [--token T] [--no-ack]
//                 [--decode-fps F]
//
// It acknowledges every frame once decoded (FRAME_ACK, PROTOCOL.md section 7: the server keeps
// at most its window of frames unacknowledged, so latency is set by the link and this decoder,
// not by buffers); --no-ack behaves as a client without the capability. --lod auto lets the
// server choose the level (up to MAX); the summary tells the level at the end and how often it
// changed. --decode-fps F makes it a slow device: it takes at least 1/F s per frame.
// Latency is sample capture → decoded here, on the server's clock: timestamps are system-clock
// microseconds, so on one host they compare directly; across hosts the PING offset corrects them.
// --dump writes each keyframe's Draco payload as DIR/keyframe-<seq>.drc (the bytes received)
// and the first and last frames' meshes as DIR/frame-<seq>.ply. Per-frame updates in the integer
// formats are applied on the quantisation grid of the stream's record (STREAM_LIST).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <boost/asio.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>
#include <utility>

#include "client_transport.h"
#include "codec/frame_decoder.h"
#include "core/file_io.h"
#include "mesh/mesh_io.h"
#include "mesh/triangle_mesh.h"
#include "protocol/cpp/clock_sync.h"
#include "protocol/cpp/codec.h"
#include "protocol/cpp/frame_acks.h"
#include "stream_grid.h"

namespace handcast {
namespace {

std::uint64_t Now() { return ClientNowMicros(); }
std::vector<std::uint8_t> Encode(const protocol::Message& m) { return EncodeClientMessage(m); }

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t i =
      std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5));
  return v[i];
}

struct Args {
  std::string url, stream, dump, json, token;
  std::string ca;  // --ca: the CA file a wss:// or tls:// server is checked against
  long frames = 0;
  double seconds = 0.0;
  double warmup = 0.0;  // the first seconds are left out of the figures
  int lod = 0;          // the level, or with auto_lod the highest one
  bool auto_lod = false;
  bool no_wrinkles = false;  // the variant without wrinkles (SUBSCRIBE option no_wrinkles)
  bool ack = true;
  bool meshopt = true;
  double decode_fps = 0.0;  // > 0: at most this many frames decoded a second
};

int Run(const Args& a) {
  auto url = ParseClientUrl(a.url);
  if (!url.ok()) {
    std::fprintf(stderr, "handcast-view: %s\n", url.status().message().c_str());
    return 2;
  }
  url->ca_file = a.ca;
  boost::asio::io_context io;
  auto transport = ClientTransport::Connect(io, *url, std::chrono::seconds(5));
  if (!transport.ok()) {
    std::fprintf(stderr, "handcast-view: %s\n", transport.status().message().c_str());
    return 1;
  }
  auto t = *transport;
  if (!a.dump.empty()) std::filesystem::create_directories(a.dump);

  FrameDecoder decoder;
  std::uint32_t stream_id = 0;
  protocol::FrameAcks acks;  // which frames to acknowledge (sparse once WELCOME grants it)
  std::vector<double> latency_ms;
  std::vector<protocol::ClockSample> clock;
  long frames = 0, keyframes = 0, dropped = 0, measured_frames = 0;
  std::uint64_t bytes = 0, last_seq = 0;
  int lod_now = -1, lod_switches = 0;
  // Per second of the run (from the start, warm-up included): frames, latencies, the level.
  struct Second {
    long frames = 0;
    std::vector<double> latency_ms;
    int lod = -1;
  };
  std::vector<Second> seconds;
  auto slow_until = std::chrono::steady_clock::now();
  std::size_t vertices = 0;
  int exit_code = 0;
  std::string failure;
  bool done = false;
  const auto start = std::chrono::steady_clock::now();
  boost::asio::steady_timer ticker(io);

  auto finish = [&](int code, std::string why) {
    if (done) return;
    done = true;
    exit_code = code;
    failure = std::move(why);
    ticker.cancel();
    t->Close();
    io.stop();
  };
  std::vector<glm::vec3> ply_normals;
  auto write_ply = [&](std::uint64_t seq) {
    const auto& f = decoder.frame();
    // Keyframes carry no normals unless the stream sends them: computed here from the triangles.
    ply_normals = f.normals;
    if (ply_normals.size() != f.positions_m.size()) {
      ply_normals.resize(f.positions_m.size());
      ComputeVertexNormals(f.positions_m, f.indices, ply_normals);
    }
    const Status st = WriteMesh(a.dump + "/frame-" + std::to_string(seq) + ".ply", f.positions_m,
                                ply_normals, f.indices, f.compression);
    if (!st.ok()) std::fprintf(stderr, "handcast-view: %s\n", st.message().c_str());
  };

  t->Start(
      [&](std::span<const std::uint8_t> bytes_in) {
        protocol::ErrorCode code;
        if (bytes_in.size() > 2 &&
            bytes_in[2] == static_cast<std::uint8_t>(protocol::MessageType::kFrame)) {
          const std::uint64_t arrived_at = Now();
          auto fv = protocol::DecodeFrameView(bytes_in, &code);
          if (!fv.ok()) return finish(1, "bad FRAME from the server: " + fv.status().message());
          if (fv->header.stream_id != stream_id) return;
          const bool measuring =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >=
              a.warmup;
          if (measuring) dropped += fv->header.dropped_since_last;
          if (fv->header.dropped_since_last > 0) decoder.NoteFrameLost();
          if (lod_now != fv->header.lod) {
            if (lod_now >= 0) ++lod_switches;
            lod_now = fv->header.lod;
          }
          auto kind = decoder.DecodeFramePayload(fv->payload, fv->header.root, fv->header.sequence);
          if (a.decode_fps > 0) {  // a slow device: this frame takes at least 1/F s
            const auto now = std::chrono::steady_clock::now();
            slow_until = std::max(slow_until, now) +
                         std::chrono::microseconds(static_cast<long>(1e6 / a.decode_fps));
            std::this_thread::sleep_until(slow_until);
          }
          const std::uint64_t decoded_at = Now();
          const std::optional<std::uint16_t> ack_frames =
              a.ack ? acks.OnFrame(fv->header) : std::nullopt;
          if (ack_frames) {
            protocol::FrameAck ack;
            ack.frames = *ack_frames;
            ack.stream_id = stream_id;
            ack.sequence = fv->header.sequence;
            ack.lod = fv->header.lod;
            ack.bytes = static_cast<std::uint32_t>(bytes_in.size());
            ack.decode_us = static_cast<std::uint32_t>(
                std::min<std::uint64_t>(decoded_at - arrived_at, 0xffffffffu));
            ack.send_us = fv->header.send_us;
            t->Send(Encode(ack));
          }
          if (!kind.ok()) {
            // Updates after a lost frame wait for the keyframe we ask for.
            t->Send(Encode(protocol::KeyframeRequest{stream_id}));
            return;
          }
          // A keyframe the server re-sends from its cache (the first frame of a subscription,
          // or the answer to a keyframe request: PROTOCOL.md section 7) is followed at once by
          // the update that replaces it; its age is not what the viewer shows.
          const bool resent_keyframe =
              *kind == PayloadKind::kKeyframe && (frames == 0 || fv->header.sequence <= last_seq);
          ++frames;
          if (measuring) {
            ++measured_frames;
            bytes += bytes_in.size();
          }
          last_seq = std::max(last_seq, fv->header.sequence);
          vertices = decoder.frame().vertex_count();
          const std::int64_t offset =
              clock.empty() ? 0 : protocol::BestClockSample(clock).offset_us;
          const double lat = (static_cast<double>(decoded_at) + static_cast<double>(offset) -
                              static_cast<double>(fv->header.capture_us)) /
                             1000.0;
          if (!resent_keyframe && measuring) latency_ms.push_back(lat);
          {
            const auto second = static_cast<std::size_t>(
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
            if (seconds.size() <= second) seconds.resize(second + 1);
            ++seconds[second].frames;
            if (!resent_keyframe) seconds[second].latency_ms.push_back(lat);
            seconds[second].lod = fv->header.lod;
          }
          if (*kind == PayloadKind::kKeyframe) {
            ++keyframes;
            if (!a.dump.empty()) {
              const std::string p =
                  a.dump + "/keyframe-" + std::to_string(fv->header.sequence) + ".drc";
              // The Draco bytes (after a root frame's transform: DecodedFrame is local there).
              const auto draco =
                  fv->header.root ? fv->payload.subspan(kFrameRootBytes) : fv->payload;
              (void)WriteFileAtomically(
                  p, std::string_view(reinterpret_cast<const char*>(draco.data()), draco.size()));
            }
          }
          if (!a.dump.empty() && frames == 1) write_ply(fv->header.sequence);
          if (a.frames > 0 && frames >= a.frames) {
            if (!a.dump.empty()) write_ply(fv->header.sequence);
            finish(0, "");
          }
          return;
        }
        auto m = protocol::DecodeMessage(bytes_in, &code);
        if (!m.ok()) return finish(1, "bad message from the server: " + m.status().message());
        if (auto* welcome = std::get_if<protocol::Welcome>(&*m)) {
          acks.SetSparse(a.ack && (welcome->capabilities & protocol::kCapSparseAcks) != 0);
        } else if (auto* e = std::get_if<protocol::Error>(&*m)) {
          // A refused SUBSCRIBE (a level or an option the stream does not offer) ends the run.
          if (e->closing || stream_id == 0 ||
              e->related_type == static_cast<std::uint8_t>(protocol::MessageType::kSubscribe))
            return finish(1, "server error: " + e->text);
          std::fprintf(stderr, "handcast-view: server: %s\n", e->text.c_str());
        } else if (auto* list = std::get_if<protocol::StreamList>(&*m)) {
          if (stream_id != 0) return;
          std::string names;
          for (const auto& s : list->streams) {
            names += (names.empty() ? "" : ", ") + s.name;
            if (s.name == a.stream) {
              stream_id = s.stream_id;
              decoder = DecoderFor(s);
              if (!a.auto_lod && a.lod >= static_cast<int>(s.vertex_counts.size()))
                return finish(1, "stream '" + a.stream + "' has levels of detail 0.." +
                                     std::to_string(s.vertex_counts.size() - 1));
            }
          }
          if (stream_id == 0)
            return finish(1, "no stream '" + a.stream + "' on the server (it has: " + names + ")");
          protocol::Subscribe sub;
          sub.stream_id = stream_id;
          sub.lod = static_cast<std::uint8_t>(a.lod);
          sub.auto_lod = a.auto_lod;
          sub.options = a.no_wrinkles ? protocol::kOptionNoWrinkles : 0u;
          sub.want_stretch = true;
          sub.want_normals = true;
          t->Send(Encode(sub));
        } else if (auto* ping = std::get_if<protocol::Ping>(&*m)) {
          t->Send(EncodePongFor(*ping));
        } else if (auto* pong = std::get_if<protocol::Pong>(&*m)) {
          clock.push_back(protocol::MeasureClock(*pong, Now()));
          if (clock.size() > 16) clock.erase(clock.begin());
        }
      },
      [&](const std::string& why) { finish(frames > 0 && a.frames == 0 ? 0 : 1, why); });

  protocol::Hello hello;
  hello.roles = protocol::kRoleViewer;
  hello.capabilities = protocol::kCapDeltaFrames | protocol::kCapNormals | protocol::kCapStretch |
                       protocol::kCapRootFrames;
  if (a.ack) hello.capabilities |= protocol::kCapFrameAck | protocol::kCapSparseAcks;
  if (a.meshopt) hello.capabilities |= protocol::kCapMeshoptUpdates;
  hello.token = a.token;
  hello.client_name = "handcast-view";
  t->Send(Encode(hello));

  // Ping once a second (clock offset, and TCP keep-alive); stop on --seconds.
  std::function<void()> tick = [&] {
    ticker.expires_after(std::chrono::milliseconds(250));
    ticker.async_wait([&](boost::system::error_code ec) {
      if (ec || done) return;
      const double elapsed =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (a.seconds > 0 && elapsed >= a.seconds) return finish(0, "");
      if (stream_id == 0 && elapsed > 10.0)
        return finish(1, "no answer from the server within 10 s");
      t->Send(Encode(protocol::Ping{Now()}));
      tick();
    });
  };
  tick();
  io.run();

  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double measured = std::max(0.0, elapsed - a.warmup);
  nlohmann::json summary = {
      {"frames", frames},
      {"keyframes", keyframes},
      {"dropped", dropped},
      {"vertices", vertices},
      {"bytes_per_frame",
       measured_frames ? static_cast<double>(bytes) / static_cast<double>(measured_frames) : 0.0},
      {"seconds", elapsed},
      {"warmup_seconds", a.warmup},
      {"fps", measured > 0 ? static_cast<double>(measured_frames) / measured : 0.0},
      {"lod_final", lod_now},
      {"lod_switches", lod_switches},
      {"latency_ms",
       {{"p50", Percentile(latency_ms, 0.5)},
        {"p90", Percentile(latency_ms, 0.9)},
        {"p99", Percentile(latency_ms, 0.99)},
        {"max",
         latency_ms.empty() ? 0.0 : *std::max_element(latency_ms.begin(), latency_ms.end())}}}};
  nlohmann::json series = nlohmann::json::array();
  for (std::size_t i = 0; i < seconds.size(); ++i)
    series.push_back({{"t", i},
                      {"frames", seconds[i].frames},
                      {"lod", seconds[i].lod},
                      {"latency_p50_ms", Percentile(seconds[i].latency_ms, 0.5)},
                      {"latency_p99_ms", Percentile(seconds[i].latency_ms, 0.99)}});
  summary["seconds_series"] = std::move(series);
  if (!failure.empty()) std::fprintf(stderr, "handcast-view: %s\n", failure.c_str());
  std::printf(
      "handcast-view: %ld frames (%ld keyframes, %ld dropped), %zu vertices, %.0f bytes/frame, "
      "%.1f fps, latency p50 %.2f ms p99 %.2f ms, level %d (%d changes)\n",
      frames, keyframes, dropped, vertices, summary["bytes_per_frame"].get<double>(),
      summary["fps"].get<double>(), summary["latency_ms"]["p50"].get<double>(),
      summary["latency_ms"]["p99"].get<double>(), lod_now, lod_switches);
  if (!a.json.empty()) {
    const Status st = WriteFileAtomically(a.json, summary.dump(1) + "\n");
    if (!st.ok()) std::fprintf(stderr, "handcast-view: %s\n", st.message().c_str());
  }
  if (exit_code == 0 && frames == 0) return 1;
  return exit_code;
}

}  // namespace
}  // namespace handcast

int main(int argc, char** argv) {
  handcast::Args a;
  CLI::App app{"handcast-view: subscribe to a handcast stream, decode its frames, report latency"};
  app.add_option("--url", a.url, "ws://, wss://, tcp:// or tls://host:port")->required();
  app.add_option("--ca", a.ca,
                 "PEM file of the CA(s) a wss:// or tls:// server's certificate must chain to "
                 "(default: the system's certificate store)");
  app.add_option("--stream", a.stream, "stream name")->required();
  app.add_option("--frames", a.frames, "stop after N decoded frames");
  app.add_option("--seconds", a.seconds, "stop after S seconds");
  std::string lod = "0";
  app.add_option(
         "--lod", lod,
         "level of detail (0 = the coarsest), or auto[:MAX]: the server chooses (up to MAX)")
      ->check([](const std::string& v) -> std::string {
        if (v == "auto") return "";
        const std::string digits = v.starts_with("auto:") ? v.substr(5) : v;
        return digits.size() == 1 && digits[0] >= '0' && digits[0] <= '7'
                   ? ""
                   : "expected 0..7, auto or auto:MAX";
      });
  app.add_flag("--no-wrinkles", a.no_wrinkles,
               "the stream's mesh without wrinkles (its variant no_wrinkles; refused by the "
               "server where the stream does not offer it)");
  app.add_option("--warmup", a.warmup, "leave the first S seconds out of the figures");
  app.add_flag("!--no-ack", a.ack, "do not acknowledge frames (a client without flow control)");
  app.add_flag(
      "!--no-meshopt", a.meshopt,
      "ask for the stream's Draco updates, not meshopt updates (capability meshopt_updates)");
  app.add_option("--decode-fps", a.decode_fps, "decode at most F frames a second (a slow device)");
  app.add_option("--dump", a.dump, "write keyframes (.drc) and the first/last frame (.ply) here");
  app.add_option("--json", a.json, "write a summary JSON");
  app.add_option("--token", a.token, "token, if the server wants one for viewing");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (a.frames <= 0 && a.seconds <= 0) a.seconds = 5.0;
  a.auto_lod = lod.starts_with("auto");
  a.lod = lod == "auto" ? 255 : (lod[lod.size() - 1] - '0');
  if (a.auto_lod && !a.ack) {
    std::fprintf(stderr, "handcast-view: --lod auto needs acknowledgements (not --no-ack)\n");
    return 2;
  }
  return handcast::Run(a);
}
