// handcast-load's measurement: N viewers (and optionally M publishers) against one server, from
// one process on one thread with asynchronous I/O. Every viewer reads and checks every FRAME
// header (latency sample capture → received, the server's receipt → send, drops, bytes); a few
// viewers also decode every payload with Draco (latency → decoded). With a ramp, viewers are
// added step by step and each step is judged against a latency threshold.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"
#include "latency_histogram.h"

namespace handcast {

struct LoadOptions {
  std::string url;                   // ws://, wss://, tcp:// or tls://host:port
  std::string ca_file;               // --ca for wss:// and tls:// ("" : the system's store)
  std::vector<std::string> streams;  // viewers are spread over these, round robin
  int viewers = 1;
  int lod = 1;                   // the level, or with auto_lod the highest (255: any)
  bool auto_lod = false;         // the server chooses each viewer's level (needs ack)
  bool ack = true;               // viewers acknowledge frames (FRAME_ACK: flow control)
  bool meshopt = true;           // meshopt updates (capability meshopt_updates)
  bool sparse_acks = true;       // only the frames the server asks for (capability sparse_acks)
  double seconds = 10.0;         // measured time (after every viewer is connected)
  double warmup_s = 1.0;         // after the last viewer connected, not measured
  int ramp = 0;                  // > 0: start with `ramp` viewers, add `ramp` per step
  double step_s = 5.0;           // length of a ramp step
  double threshold_ms = 20.0;    // a ramp step holds while p99 < threshold and
  double fps_ratio = 0.95;       // the median viewer's frame rate ≥ fps_ratio × the stream's
  bool stop_at_crossing = true;  // ramp: stop after the first step that does not hold
  int decoders = 2;              // viewers that also decode every payload with Draco
  bool want_stretch = true;
  bool no_wrinkles = false;  // viewers watch the variant without wrinkles (option no_wrinkles)
  std::string token;
  int publishers = 0;          // publish to the first `publishers` live streams listed
  std::string publish_log;     // handcast log or LeapJS .json.lz (see handcast-send)
  std::string publish_rig;     // rig to convert a Leap recording for
  int server_pid = 0;          // > 0: report that process's CPU too
  bool stall = false;          // viewers stop reading after their first frame (stalled viewers)
  int connects_per_tick = 64;  // connections opened per 10 ms while ramping up
  bool progress = true;        // the progress line on stderr
};

struct LatencySummary {
  double p50 = 0, p90 = 0, p99 = 0, p999 = 0, max = 0, mean = 0;
  std::uint64_t count = 0;
};
LatencySummary Summarise(const LatencyHistogram& h);  // in milliseconds

struct LoadSecond {  // one second of the run, for the time series
  double t_s = 0;
  int viewers_connected = 0;
  std::uint64_t frames = 0, dropped = 0, bytes = 0;
  double fps_per_viewer = 0;  // frames / viewers connected
  LatencySummary latency;     // capture → received
};

struct LoadStep {  // one step of a ramp
  int viewers = 0;
  int connected = 0;
  LatencySummary latency;
  double fps_min = 0, fps_median = 0;
  std::uint64_t dropped = 0;
  double cpu_server_percent = -1, cpu_tester_percent = 0,
         cpu_machine_percent = 0;  // during the step
  bool held = false;
};

struct LoadResults {
  LoadOptions options;
  bool websocket = true;
  int viewers_connected = 0;
  double measured_s = 0;
  double stream_fps = 0;  // the streams' tick rate, from the sequence numbers
  std::uint64_t frames_received = 0, frames_dropped = 0, keyframes = 0, bytes = 0, errors = 0;
  std::uint64_t frames_decoded = 0, decode_failures = 0, vertices = 0;
  std::uint64_t lod_switches = 0;   // level changes seen in the frames, all viewers
  std::vector<int> viewers_at_lod;  // at the end: viewers per level (index = level)
  std::vector<std::pair<std::string, std::uint64_t>> errors_by_reason;
  LatencyHistogram latency;          // capture → received, µs, measured window
  LatencyHistogram latency_decoded;  // capture → decoded (decoding viewers)
  LatencyHistogram server;           // server receipt → send (FRAME header), µs
  LatencyHistogram setup;            // connect → WELCOME, µs, every viewer
  LatencyHistogram open;  // connect → transport open (TCP, TLS handshake, upgrade), µs
  double fps_min = 0, fps_median = 0, fps_max = 0;
  double bytes_per_second = 0;
  double cpu_tester_percent = 0, cpu_server_percent = -1,
         cpu_machine_percent = 0;  // of one core; machine: of all
  double server_rss_mb_start = 0, server_rss_mb_peak = 0, server_rss_mb_end = 0;  // with server_pid
  int publishers_connected = 0;
  std::uint64_t samples_sent = 0;
  std::vector<LoadSecond> seconds;
  std::vector<LoadStep> steps;
  int capacity = 0;  // ramp: the most viewers whose step held (0 without a ramp)
};

// Runs the load. A target that cannot be used (server absent, no such stream, refused token,
// no answer) ends it early with an error naming what was wrong.
StatusOr<LoadResults> RunLoad(const LoadOptions& options);

}  // namespace handcast
