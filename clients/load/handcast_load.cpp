// handcast-load: many viewers (and optionally publishers) against one handcast-server, from one
// process with asynchronous I/O, measuring latency, frame rate, drops and bytes.
//
//   handcast-load --url URL --stream NAME[,NAME...] --viewers N [--publishers M] [--seconds S]
//                 [--ramp R] [--lod L] [--json OUT.json] [--report OUT.html]
//
// Prints a progress line while it runs and a summary at the end. A target it cannot use (no
// server, no such stream, refused token, no answer) ends the run with a message and exit 1;
// bad arguments exit 2.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <sstream>

#include "core/file_io.h"
#include "load_report.h"
#include "load_run.h"

namespace {

std::vector<std::string> SplitCommas(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string part; std::getline(in, part, ',');)
    if (!part.empty()) out.push_back(part);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  handcast::LoadOptions o;
  std::string streams, json_path, report_path;
  bool quiet = false;
  o.publish_log = std::string(HANDCAST_SOURCE_DIR) +
                  "/node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz";
  o.publish_rig = std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json";
  CLI::App app{"handcast-load: load and latency tester for handcast-server"};
  app.add_option("--url", o.url, "ws://, wss://, tcp:// or tls://host:port")->required();
  app.add_option("--ca", o.ca_file,
                 "PEM file of the CA(s) a wss:// or tls:// server's certificate must chain to "
                 "(default: the system's certificate store)");
  app.add_option("--stream", streams,
                 "stream name(s), comma-separated: viewers are spread over them")
      ->required();
  app.add_option("--viewers", o.viewers, "viewers to open (with --ramp: the most)")
      ->check(CLI::Range(1, 100000));
  app.add_option("--publishers", o.publishers,
                 "publishers, one per live stream of the server (first M in its list)")
      ->check(CLI::Range(0, 1000));
  app.add_option("--seconds", o.seconds,
                 "measured seconds, after every viewer connected and the warm-up")
      ->check(CLI::PositiveNumber);
  app.add_option("--warmup", o.warmup_s,
                 "seconds between the last viewer connecting and the measurement")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--ramp", o.ramp, "start with R viewers and add R per step up to --viewers")
      ->check(CLI::Range(0, 100000));
  app.add_option("--step-seconds", o.step_s, "measured seconds per ramp step")
      ->check(CLI::PositiveNumber);
  app.add_option("--threshold-ms", o.threshold_ms,
                 "ramp: a step holds while p99 is below this (and see --fps-ratio)")
      ->check(CLI::PositiveNumber);
  app.add_option(
         "--fps-ratio", o.fps_ratio,
         "ramp: a step holds while the median viewer gets this share of the stream's frames")
      ->check(CLI::Range(0.0, 1.0));
  app.add_flag("!--no-stop", o.stop_at_crossing,
               "ramp: go on to --viewers after a step that does not hold");
  std::string lod = std::to_string(o.lod);
  app.add_option("--lod", lod, "level of detail to subscribe to, or auto: the server chooses")
      ->check(CLI::IsMember({"0", "1", "2", "3", "4", "5", "6", "7", "auto"}));
  app.add_flag("!--no-ack", o.ack,
               "viewers do not acknowledge frames (clients without flow control)");
  app.add_flag("!--no-meshopt", o.meshopt,
               "viewers ask for Draco updates (clients without capability meshopt_updates)");
  app.add_flag("!--dense-acks", o.sparse_acks,
               "viewers acknowledge every frame (clients without capability sparse_acks)");
  app.add_option("--decoders", o.decoders, "viewers that also decode every payload with Draco")
      ->check(CLI::Range(0, 100000));
  app.add_flag(
      "--stall", o.stall,
      "viewers stop reading after their first frame (measure the server with stalled viewers)");
  app.add_flag("!--no-stretch", o.want_stretch, "do not ask for the stretch attribute");
  app.add_flag("--no-wrinkles", o.no_wrinkles,
               "viewers watch the streams' variant without wrinkles (option no_wrinkles)");
  app.add_option("--token", o.token, "token, if the server wants one");
  app.add_option("--publish-log", o.publish_log,
                 "publishers' samples: a handcast log or a LeapJS .json.lz");
  app.add_option("--publish-rig", o.publish_rig, "rig to convert a Leap recording for");
  app.add_option("--server-pid", o.server_pid,
                 "report this process's CPU use too (the server, on this host)");
  app.add_option("--json", json_path, "write the summary JSON here");
  app.add_option("--report", report_path, "write an HTML report with plots here (needs gnuplot)");
  app.add_flag("--quiet", quiet, "no progress line");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  o.streams = SplitCommas(streams);
  o.auto_lod = lod == "auto";
  o.lod = o.auto_lod ? 255 : std::stoi(lod);
  if (o.auto_lod && !o.ack) {
    std::fprintf(stderr, "handcast-load: --lod auto needs acknowledgements (not --no-ack)\n");
    return 2;
  }
  o.progress = !quiet;
  if (o.streams.empty()) {
    std::fprintf(stderr, "handcast-load: --stream: at least one name\n");
    return 2;
  }
  auto r = handcast::RunLoad(o);
  if (o.progress) std::fprintf(stderr, "\n");
  if (!r.ok()) {
    std::fprintf(stderr, "handcast-load: %s\n", r.status().message().c_str());
    return r.status().code() == handcast::StatusCode::kInvalidArgument ? 2 : 1;
  }
  const auto j = handcast::LoadResultsJson(*r);
  const auto& l = j["latency_ms"];
  std::printf(
      "handcast-load: %d viewers (%s), %.1f s: %llu frames, %llu dropped, %llu errors; latency p50 "
      "%.2f p99 %.2f "
      "p99.9 %.2f max %.2f ms; fps/viewer min %.1f median %.1f; %.1f MB/s",
      r->viewers_connected, r->websocket ? "ws" : "tcp", r->measured_s,
      static_cast<unsigned long long>(r->frames_received),
      static_cast<unsigned long long>(r->frames_dropped),
      static_cast<unsigned long long>(r->errors), l["p50"].get<double>(), l["p99"].get<double>(),
      l["p999"].get<double>(), l["max"].get<double>(), r->fps_min, r->fps_median,
      r->bytes_per_second / 1e6);
  if (o.ramp > 0) std::printf("; capacity %d viewers (p99 < %.1f ms)", r->capacity, o.threshold_ms);
  std::printf("\n");
  int code = 0;
  if (!json_path.empty()) {
    const auto st = handcast::WriteFileAtomically(json_path, j.dump(1) + "\n");
    if (!st.ok()) {
      std::fprintf(stderr, "handcast-load: %s\n", st.message().c_str());
      code = 1;
    }
  }
  if (!report_path.empty()) {
    const auto st = handcast::WriteLoadReport(*r, report_path);
    if (!st.ok()) {
      std::fprintf(stderr, "handcast-load: report %s: %s\n", report_path.c_str(),
                   st.message().c_str());
      if (st.code() != handcast::StatusCode::kUnsupported) code = 1;
    }
  }
  if (o.server_pid > 0)
    std::printf("handcast-load: server RSS %.1f MB at start, peak %.1f MB, %.1f MB at the end\n",
                r->server_rss_mb_start, r->server_rss_mb_peak, r->server_rss_mb_end);
  if (r->frames_received == 0 && !o.stall) {
    std::fprintf(stderr, "handcast-load: no frames received\n");
    code = 1;
  }
  return code;
}
