#include "load_run.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <boost/asio.hpp>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <utility>

#include "client_transport.h"
#include "codec/frame_decoder.h"
#include "protocol/cpp/clock_sync.h"
#include "protocol/cpp/codec.h"
#include "protocol/cpp/frame_acks.h"
#include "publish_samples.h"
#include "stream_grid.h"

namespace handcast {

LatencySummary Summarise(const LatencyHistogram& h) {
  auto ms = [](std::uint64_t us) { return static_cast<double>(us) / 1000.0; };
  LatencySummary s;
  s.count = h.count();
  s.p50 = ms(h.ValueAtPercentile(50));
  s.p90 = ms(h.ValueAtPercentile(90));
  s.p99 = ms(h.ValueAtPercentile(99));
  s.p999 = ms(h.ValueAtPercentile(99.9));
  s.max = ms(h.max());
  s.mean = h.mean() / 1000.0;
  return s;
}

namespace {

namespace asio = boost::asio;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// CPU time of a process (utime + stime of /proc/PID/stat) in seconds; -1 when unreadable.
double ProcessCpuSeconds(int pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(f, line)) return -1.0;
  const std::size_t paren = line.rfind(')');  // the command name may hold spaces
  if (paren == std::string::npos) return -1.0;
  std::istringstream in(line.substr(paren + 2));
  std::string field;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && in >> field; ++i) {
    if (i == 14) utime = std::stoull(field);
    if (i == 15) stime = std::stoull(field);
  }
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

double SelfCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  auto s = [](const timeval& t) {
    return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_usec) / 1e6;
  };
  return s(u.ru_utime) + s(u.ru_stime);
}

// Busy and total jiffies of the whole machine (/proc/stat "cpu" line).
std::pair<double, double> MachineJiffies() {
  std::ifstream f("/proc/stat");
  std::string cpu;
  double v[10] = {};
  f >> cpu;
  for (double& x : v) f >> x;
  const double idle = v[3] + v[4];
  double total = 0;
  for (int i = 0; i < 8; ++i) total += v[i];
  return {total - idle, total};
}

struct CpuMark {
  double self = 0, server = -1, busy = 0, total = 0;
  Clock::time_point at;
};

CpuMark MarkCpu(int server_pid) {
  CpuMark m;
  m.self = SelfCpuSeconds();
  m.server = server_pid > 0 ? ProcessCpuSeconds(server_pid) : -1.0;
  std::tie(m.busy, m.total) = MachineJiffies();
  m.at = Clock::now();
  return m;
}

// Resident memory of a process in MB (VmRSS of /proc/PID/status); 0 when unreadable.
double ProcessRssMb(int pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(f, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0.0;
}

void RaiseFileLimit() {
  rlimit r{};
  if (getrlimit(RLIMIT_NOFILE, &r) == 0 && r.rlim_cur < r.rlim_max) {
    r.rlim_cur = r.rlim_max;
    (void)setrlimit(RLIMIT_NOFILE, &r);
  }
}

enum class ViewerState { kConnecting, kWelcoming, kSubscribed, kClosed };

struct Viewer {
  int index = 0;
  std::string stream;
  bool decode = false;
  ViewerState state = ViewerState::kConnecting;
  std::shared_ptr<ClientTransport> transport;
  Clock::time_point started;
  std::uint32_t stream_id = 0;
  std::uint64_t frames_in_window = 0;  // frames since the current window (run or ramp step) began
  std::uint64_t frames = 0;
  std::uint64_t last_seq = 0;
  int lod = -1;  // of the last frame
  protocol::FrameAcks acks;
  std::optional<FrameDecoder> decoder;
};

struct Publisher {
  std::string stream;
  std::shared_ptr<ClientTransport> transport;
  bool welcomed = false;
  std::size_t next = 0;
  double loop_offset_s = 0;
};

class LoadRun {
 public:
  LoadRun(const LoadOptions& options, const ClientUrl& url)
      : o_(options), url_(url), ticker_(io_), pump_(io_) {
    results_.options = options;
    results_.websocket = url.websocket;
  }

  StatusOr<LoadResults> Go() {
    RaiseFileLimit();
    if (o_.publishers > 0) {
      auto samples = LoadPublishSamples(o_.publish_log, o_.publish_rig);
      if (!samples.ok()) return samples.status();
      samples_ = std::move(samples).value();
    }
    start_ = Clock::now();
    if (o_.server_pid > 0)
      results_.server_rss_mb_start = results_.server_rss_mb_peak = ProcessRssMb(o_.server_pid);
    target_ = o_.ramp > 0 ? std::min(o_.ramp, o_.viewers) : o_.viewers;
    viewers_.reserve(static_cast<std::size_t>(o_.viewers));
    Pump();
    Tick();
    io_.run();
    if (!fatal_.ok()) return fatal_;
    Finish();
    return std::move(results_);
  }

 private:
  // --- connections -------------------------------------------------------------------------
  // Opens viewers up to target_, a batch per 10 ms (a burst of thousands of SYNs at once would
  // overflow the server's accept backlog and measure that instead).
  void Pump() {
    int opened = 0;
    while (static_cast<int>(viewers_.size()) < target_ && opened < o_.connects_per_tick) {
      OpenViewer(static_cast<int>(viewers_.size()));
      ++opened;
    }
    if (static_cast<int>(viewers_.size()) < target_) {
      pump_.expires_after(std::chrono::milliseconds(10));
      pump_.async_wait([this](boost::system::error_code ec) {
        if (!ec && !stopping_) Pump();
      });
    }
  }

  void OpenViewer(int index) {
    auto v = std::make_shared<Viewer>();
    v->index = index;
    v->stream = o_.streams[static_cast<std::size_t>(index) % o_.streams.size()];
    v->decode = index < o_.decoders;
    v->started = Clock::now();
    viewers_.push_back(v);
    ClientTransport::AsyncConnect(
        io_, url_, std::chrono::seconds(5),
        [this, v](StatusOr<std::shared_ptr<ClientTransport>> t) {
          if (stopping_) {
            if (t.ok()) (*t)->Close();
            return;
          }
          if (!t.ok()) return ViewerFailed(*v, "connect", t.status().message());
          results_.open.Record(static_cast<std::uint64_t>(
              std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - v->started)
                  .count()));
          v->transport = *t;
          v->state = ViewerState::kWelcoming;
          v->transport->Start(
              [this, v](std::span<const std::uint8_t> bytes) { OnMessage(*v, bytes); },
              [this, v](const std::string& why) {
                if (v->state != ViewerState::kClosed && !stopping_) ViewerFailed(*v, "closed", why);
              });
          protocol::Hello hello;
          hello.roles = protocol::kRoleViewer;
          hello.capabilities = protocol::kCapDeltaFrames | protocol::kCapNormals |
                               protocol::kCapStretch | protocol::kCapRootFrames;
          if (o_.ack) hello.capabilities |= protocol::kCapFrameAck;
          if (o_.ack && o_.sparse_acks) hello.capabilities |= protocol::kCapSparseAcks;
          if (o_.meshopt) hello.capabilities |= protocol::kCapMeshoptUpdates;
          hello.token = o_.token;
          hello.client_name = "handcast-load";
          v->transport->Send(EncodeClientMessage(hello));
        });
  }

  // A viewer could not be used. Before any viewer ever reached its stream, that is the target's
  // fault (absent server, wrong stream, refused token) and ends the run; after, it is counted.
  void ViewerFailed(Viewer& v, const std::string& what, const std::string& why) {
    if (v.state == ViewerState::kClosed) return;
    const bool was_subscribed = v.state == ViewerState::kSubscribed;
    v.state = ViewerState::kClosed;
    if (v.transport) v.transport->Close();
    if (was_subscribed) --connected_;
    if (ever_subscribed_ == 0)
      return Fatal(what == "connect" ? why : "viewer " + std::to_string(v.index) + ": " + why);
    ++results_.errors;
    ++errors_by_reason_[what + ": " + why];
  }

  void Fatal(std::string why) {
    if (!fatal_.ok()) return;
    fatal_ = IoError(std::move(why));
    Stop();
  }

  void Stop() {
    if (stopping_) return;
    stopping_ = true;
    ticker_.cancel();
    pump_.cancel();
    for (auto& v : viewers_)
      if (v->transport) v->transport->Close();
    for (auto& p : publishers_)
      if (p->transport) p->transport->Close();
    // Let the closes go out, then stop.
    auto t = std::make_shared<asio::steady_timer>(io_, std::chrono::milliseconds(200));
    t->async_wait([this, t](boost::system::error_code) { io_.stop(); });
  }

  // --- messages ----------------------------------------------------------------------------
  void OnMessage(Viewer& v, std::span<const std::uint8_t> bytes) {
    if (v.state == ViewerState::kClosed) return;
    protocol::ErrorCode code;
    if (bytes.size() > 2 && bytes[2] == static_cast<std::uint8_t>(protocol::MessageType::kFrame)) {
      auto f = protocol::DecodeFrameView(bytes, &code);
      if (!f.ok()) return ViewerFailed(v, "bad FRAME", f.status().message());
      if (f->header.stream_id == v.stream_id) OnFrame(v, *f, bytes.size());
      return;
    }
    auto m = protocol::DecodeMessage(bytes, &code);
    if (!m.ok()) return ViewerFailed(v, "bad message", m.status().message());
    if (auto* welcome = std::get_if<protocol::Welcome>(&*m)) {
      v.acks.SetSparse(o_.ack && o_.sparse_acks &&
                       (welcome->capabilities & protocol::kCapSparseAcks) != 0);
      results_.setup.Record(static_cast<std::uint64_t>(
          std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - v.started).count()));
    } else if (auto* list = std::get_if<protocol::StreamList>(&*m)) {
      if (v.stream_id != 0) return;
      OnStreamList(*list);
      std::string names;
      for (const auto& s : list->streams) {
        names += (names.empty() ? "" : ", ") + s.name;
        if (s.name != v.stream) continue;
        if (!o_.auto_lod && o_.lod >= static_cast<int>(s.vertex_counts.size()))
          return Fatal("stream '" + v.stream + "' has levels of detail 0.." +
                       std::to_string(s.vertex_counts.size() - 1) + ", not " +
                       std::to_string(o_.lod));
        v.stream_id = s.stream_id;
        if (v.decode) v.decoder.emplace(DecoderFor(s));
      }
      if (v.stream_id == 0)
        return Fatal("no stream '" + v.stream + "' on the server (it has: " + names + ")");
      protocol::Subscribe sub;
      sub.stream_id = v.stream_id;
      sub.lod = static_cast<std::uint8_t>(o_.lod);
      sub.auto_lod = o_.auto_lod;
      sub.want_stretch = o_.want_stretch;
      sub.want_normals = true;
      sub.options = o_.no_wrinkles ? protocol::kOptionNoWrinkles : 0u;
      v.transport->Send(EncodeClientMessage(sub));
      v.state = ViewerState::kSubscribed;
      v.started = Clock::now();  // from here: the first frame is due
      ++connected_;
      ++ever_subscribed_;
    } else if (auto* e = std::get_if<protocol::Error>(&*m)) {
      const std::string why = std::string(protocol::ErrorCodeName(e->code)) + ": " + e->text;
      if (e->closing || v.state != ViewerState::kSubscribed)
        return ViewerFailed(v, "server error", why);
      ++results_.errors;
      ++errors_by_reason_["server error: " + why];
    } else if (auto* ping = std::get_if<protocol::Ping>(&*m)) {
      v.transport->Send(EncodePongFor(*ping));
    } else if (auto* pong = std::get_if<protocol::Pong>(&*m)) {
      clock_.push_back(protocol::MeasureClock(*pong, ClientNowMicros()));
      if (clock_.size() > 32) clock_.erase(clock_.begin());
      offset_us_ = protocol::BestClockSample(clock_).offset_us;
    }
  }

  // FRAME_ACK once the viewer is done with the frame (read, or decoded).
  void Ack(Viewer& v, const protocol::FrameView& f, std::size_t message_bytes,
           std::uint64_t arrived_us) {
    if (!o_.ack) return;
    const std::optional<std::uint16_t> frames = v.acks.OnFrame(f.header);
    if (!frames) return;  // sparse acks: the server did not ask for this one
    protocol::FrameAck ack;
    ack.frames = *frames;
    ack.stream_id = v.stream_id;
    ack.sequence = f.header.sequence;
    ack.lod = f.header.lod;
    ack.bytes = static_cast<std::uint32_t>(message_bytes);
    ack.decode_us = static_cast<std::uint32_t>(ClientNowMicros() - arrived_us);
    ack.send_us = f.header.send_us;
    v.transport->Send(EncodeClientMessage(ack));
  }

  void OnFrame(Viewer& v, const protocol::FrameView& f, std::size_t message_bytes) {
    const std::uint64_t now = ClientNowMicros();
    if (v.lod != f.header.lod) {
      if (v.lod >= 0) ++results_.lod_switches;
      v.lod = f.header.lod;
    }
    const std::int64_t server_now = static_cast<std::int64_t>(now) + offset_us_;
    const auto lat = static_cast<std::uint64_t>(
        std::max<std::int64_t>(0, server_now - static_cast<std::int64_t>(f.header.capture_us)));
    // A keyframe re-sent from the stream's cache (a subscription's first frame, or the answer to
    // a keyframe request) is replaced at once by the update behind it: not counted as latency.
    const bool resent_keyframe =
        f.header.keyframe && (v.frames == 0 || f.header.sequence <= v.last_seq);
    v.last_seq = std::max(v.last_seq, f.header.sequence);
    ++v.frames;
    ++v.frames_in_window;
    if (o_.stall) v.transport->StopReading();
    second_.frames += 1;
    second_.dropped += f.header.dropped_since_last;
    second_.bytes += message_bytes;
    if (!resent_keyframe) second_latency_.Record(lat);
    if (v.index == 0 && !resent_keyframe) {  // the stream's tick rate, from its sequence numbers
      if (first_seq_ == 0) first_seq_at_ = Clock::now(), first_seq_ = f.header.sequence;
      last_seq_ = f.header.sequence;
      last_seq_at_ = Clock::now();
    }
    if (measuring_) {
      ++results_.frames_received;
      results_.frames_dropped += f.header.dropped_since_last;
      results_.bytes += message_bytes;
      if (f.header.keyframe) ++results_.keyframes;
      if (!resent_keyframe) {
        results_.latency.Record(lat);
        if (f.header.send_us >= f.header.receipt_us)
          results_.server.Record(f.header.send_us - f.header.receipt_us);
        step_latency_.Record(lat);
      }
      step_dropped_ += f.header.dropped_since_last;
    }
    if (!v.decoder) return Ack(v, f, message_bytes, now);
    if (f.header.dropped_since_last > 0) v.decoder->NoteFrameLost();
    auto kind = v.decoder->DecodeFramePayload(f.payload, f.header.root, f.header.sequence);
    Ack(v, f, message_bytes, now);
    if (!kind.ok()) {
      if (measuring_) ++results_.decode_failures;
      v.transport->Send(EncodeClientMessage(protocol::KeyframeRequest{v.stream_id}));
      return;
    }
    results_.vertices = v.decoder->frame().vertex_count();
    if (measuring_ && !resent_keyframe) {
      ++results_.frames_decoded;
      const std::int64_t decoded = static_cast<std::int64_t>(ClientNowMicros()) + offset_us_;
      results_.latency_decoded.Record(static_cast<std::uint64_t>(
          std::max<std::int64_t>(0, decoded - static_cast<std::int64_t>(f.header.capture_us))));
    }
  }

  // The first stream list starts the publishers (each takes one live stream, in list order).
  void OnStreamList(const protocol::StreamList& list) {
    if (publishers_started_ || o_.publishers <= 0) return;
    publishers_started_ = true;
    std::vector<std::string> live;
    for (const auto& s : list.streams)
      if (s.kind == protocol::StreamKind::kLive) live.push_back(s.name);
    if (static_cast<int>(live.size()) < o_.publishers)
      return Fatal("--publishers " + std::to_string(o_.publishers) + ": the server has " +
                   std::to_string(live.size()) + " live streams");
    for (int i = 0; i < o_.publishers; ++i) OpenPublisher(live[static_cast<std::size_t>(i)]);
  }

  void OpenPublisher(const std::string& stream) {
    auto p = std::make_shared<Publisher>();
    p->stream = stream;
    publishers_.push_back(p);
    ClientTransport::AsyncConnect(
        io_, url_, std::chrono::seconds(5),
        [this, p](StatusOr<std::shared_ptr<ClientTransport>> t) {
          if (stopping_) return;
          if (!t.ok()) return Fatal("publisher for '" + p->stream + "': " + t.status().message());
          p->transport = *t;
          p->transport->Start(
              [this, p](std::span<const std::uint8_t> bytes) {
                if (bytes.size() > 2 &&
                    bytes[2] == static_cast<std::uint8_t>(protocol::MessageType::kFrame))
                  return;
                protocol::ErrorCode code;
                auto m = protocol::DecodeMessage(bytes, &code);
                if (!m.ok()) return;
                if (auto* ping = std::get_if<protocol::Ping>(&*m)) {
                  p->transport->Send(EncodePongFor(*ping));
                } else if (std::holds_alternative<protocol::Welcome>(*m)) {
                  p->welcomed = true;
                  ++results_.publishers_connected;
                } else if (auto* e = std::get_if<protocol::Error>(&*m)) {
                  const std::string why =
                      std::string(protocol::ErrorCodeName(e->code)) + ": " + e->text;
                  if (e->closing || e->code == protocol::ErrorCode::kPublisherExists ||
                      e->code == protocol::ErrorCode::kForbidden ||
                      e->code == protocol::ErrorCode::kNotAuthenticated)
                    return Fatal("publisher for '" + p->stream + "' refused: " + why);
                  ++results_.errors;
                  ++errors_by_reason_["publisher: " + why];
                }
              },
              [this, p](const std::string& why) {
                if (!stopping_)
                  Fatal("publisher for '" + p->stream + "' lost its connection: " + why);
              });
          protocol::Hello hello;
          hello.roles = protocol::kRolePublisher;
          hello.token = o_.token;
          hello.client_name = "handcast-load";
          p->transport->Send(EncodeClientMessage(hello));
        });
  }

  // Sends every publisher's samples that are due, with the log's timing, looping.
  void Publish() {
    if (samples_.empty()) return;
    const double now_s = Seconds(Clock::now() - start_);
    const double duration = samples_.back().t_s - samples_.front().t_s + 1.0 / 60.0;
    for (auto& p : publishers_) {
      if (!p->welcomed) continue;
      while (true) {
        const auto& s = samples_[p->next];
        const double due = p->loop_offset_s + s.t_s - samples_.front().t_s;
        if (due > now_s) break;
        protocol::PublishSample msg;
        msg.stream_name = p->stream;
        msg.capture_us = ClientNowMicros();
        msg.body = protocol::SampleJson{s.json};
        p->transport->Send(EncodeClientMessage(msg));
        ++results_.samples_sent;
        if (++p->next == samples_.size()) {
          p->next = 0;
          p->loop_offset_s += duration;
        }
        if (p->loop_offset_s == 0 && now_s - due > 1.0)
          p->loop_offset_s = now_s;  // late start: no burst
      }
    }
  }

  // --- the clock of the run ----------------------------------------------------------------
  void Tick() {
    ticker_.expires_after(
        std::chrono::milliseconds(publishers_.empty() ? 1000 / kTicksPerSecond : 4));
    ticker_.async_wait([this](boost::system::error_code ec) {
      if (ec || stopping_) return;
      Publish();
      if (Clock::now() - last_second_ >=
          std::chrono::milliseconds(1000) - std::chrono::milliseconds(2))
        EverySecond();
      if (!stopping_) Tick();
    });
  }
  static constexpr int kTicksPerSecond = 50;

  void EverySecond() {
    const auto now = Clock::now();
    last_second_ = now;
    const double t = Seconds(now - start_);
    // Viewers stuck before their stream, or subscribed without frames.
    for (auto& v : viewers_) {
      const double waited = Seconds(now - v->started);
      if ((v->state == ViewerState::kConnecting || v->state == ViewerState::kWelcoming) &&
          waited > 10.0)
        ViewerFailed(*v, "handshake", "no answer from the server within 10 s");
      else if (v->state == ViewerState::kSubscribed && v->frames == 0 && waited > 10.0)
        ViewerFailed(*v, "no frames",
                     "subscribed to '" + v->stream +
                         "' but no FRAME within 10 s (a live stream without a publisher?)");
    }
    if (stopping_) return;
    if (o_.server_pid > 0) {
      results_.server_rss_mb_end = ProcessRssMb(o_.server_pid);
      results_.server_rss_mb_peak =
          std::max(results_.server_rss_mb_peak, results_.server_rss_mb_end);
    }
    // Ping from the decoding viewers (the clock offset, if the server is on another host).
    for (auto& v : viewers_)
      if (v->decode && v->state == ViewerState::kSubscribed)
        v->transport->Send(EncodeClientMessage(protocol::Ping{ClientNowMicros()}));
    LoadSecond s = second_;
    s.t_s = t;
    s.viewers_connected = connected_;
    s.fps_per_viewer = connected_ > 0 ? static_cast<double>(s.frames) / connected_ : 0.0;
    s.latency = Summarise(second_latency_);
    results_.seconds.push_back(s);
    second_ = {};
    second_latency_.Reset();
    if (o_.progress) Progress(s);
    Advance(now);
  }

  void Progress(const LoadSecond& s) {
    const bool tty = isatty(fileno(stderr));
    const int every = tty ? 1 : 5;
    if (!tty && static_cast<int>(s.t_s + 0.5) % every != 0) return;
    std::fprintf(
        stderr,
        "%s[%5.0f s] viewers %d/%d  fps/viewer %5.1f  p99 %6.2f ms  dropped %llu  errors %llu%s",
        tty ? "\r" : "", s.t_s, connected_, target_, s.fps_per_viewer, s.latency.p99,
        static_cast<unsigned long long>(results_.frames_dropped),
        static_cast<unsigned long long>(results_.errors), tty ? "   " : "\n");
    std::fflush(stderr);
  }

  bool AllIn() const {
    int settled = 0;
    for (const auto& v : viewers_)
      if (v->state == ViewerState::kClosed ||
          (v->state == ViewerState::kSubscribed && v->frames > 0))
        ++settled;
    return static_cast<int>(viewers_.size()) == target_ && settled == target_;
  }

  // Phases: connect every viewer of this step, warm up, measure; then the next ramp step or the
  // end. A run that cannot connect its viewers within 60 s measures what it has.
  void Advance(Clock::time_point now) {
    switch (phase_) {
      case Phase::kConnecting:
        if (AllIn() || Seconds(now - phase_at_) > 60.0) Enter(Phase::kWarmup, now);
        break;
      case Phase::kWarmup:
        if (Seconds(now - phase_at_) >= o_.warmup_s - 0.01) BeginWindow(now);
        break;
      case Phase::kMeasuring: {
        const double window = o_.ramp > 0 ? o_.step_s : o_.seconds;
        if (Seconds(now - phase_at_) < window - 0.01) break;
        EndWindow(now);
        if (o_.ramp > 0 && target_ < o_.viewers &&
            !(o_.stop_at_crossing && !results_.steps.back().held)) {
          target_ = std::min(o_.viewers, target_ + o_.ramp);
          Enter(Phase::kConnecting, now);
          Pump();
        } else {
          Stop();
        }
        break;
      }
    }
  }

  enum class Phase { kConnecting, kWarmup, kMeasuring };
  void Enter(Phase p, Clock::time_point now) {
    phase_ = p;
    phase_at_ = now;
  }

  void BeginWindow(Clock::time_point now) {
    Enter(Phase::kMeasuring, now);
    measuring_ = true;
    for (auto& v : viewers_) v->frames_in_window = 0;
    step_latency_.Reset();
    step_dropped_ = 0;
    cpu_begin_ = MarkCpu(o_.server_pid);
  }

  void EndWindow(Clock::time_point now) {
    measuring_ = false;
    const double window = Seconds(now - phase_at_);
    results_.measured_s += window;
    const CpuMark end = MarkCpu(o_.server_pid);
    cpu_self_s_ += end.self - cpu_begin_.self;
    if (end.server >= 0 && cpu_begin_.server >= 0) cpu_server_s_ += end.server - cpu_begin_.server;
    cpu_busy_ += end.busy - cpu_begin_.busy;
    cpu_total_ += end.total - cpu_begin_.total;
    std::vector<double> fps;
    for (const auto& v : viewers_)
      if (v->state == ViewerState::kSubscribed)
        fps.push_back(static_cast<double>(v->frames_in_window) / window);
    fps_ = fps;
    LoadStep step;
    step.viewers = target_;
    step.connected = connected_;
    step.latency = Summarise(step_latency_);
    step.fps_min = fps.empty() ? 0 : *std::min_element(fps.begin(), fps.end());
    step.fps_median = Median(fps);
    step.dropped = step_dropped_;
    step.cpu_tester_percent = 100.0 * (end.self - cpu_begin_.self) / window;
    if (end.server >= 0 && cpu_begin_.server >= 0)
      step.cpu_server_percent = 100.0 * (end.server - cpu_begin_.server) / window;
    if (end.total > cpu_begin_.total)
      step.cpu_machine_percent =
          100.0 * (end.busy - cpu_begin_.busy) / (end.total - cpu_begin_.total);
    const double rate = StreamFps();
    step.held = step.connected == step.viewers && step.latency.count > 0 &&
                step.latency.p99 < o_.threshold_ms &&
                (rate <= 0 || step.fps_median >= o_.fps_ratio * rate);
    results_.steps.push_back(step);
  }

  double StreamFps() const {
    const double dt = Seconds(last_seq_at_ - first_seq_at_);
    return dt > 0.5 ? static_cast<double>(last_seq_ - first_seq_) / dt : 0.0;
  }

  void Finish() {
    results_.viewers_connected = connected_;
    for (const auto& v : viewers_)
      if (v && v->lod >= 0) {
        const auto l = static_cast<std::size_t>(v->lod);
        if (results_.viewers_at_lod.size() <= l) results_.viewers_at_lod.resize(l + 1, 0);
        ++results_.viewers_at_lod[l];
      }
    results_.stream_fps = StreamFps();
    if (!fps_.empty()) {
      results_.fps_min = *std::min_element(fps_.begin(), fps_.end());
      results_.fps_max = *std::max_element(fps_.begin(), fps_.end());
      results_.fps_median = Median(fps_);
    }
    if (o_.ramp > 0) {
      for (const auto& s : results_.steps)
        if (s.held) results_.capacity = std::max(results_.capacity, s.viewers);
      const LoadStep& last = results_.steps.empty() ? LoadStep{} : results_.steps.back();
      results_.fps_min = last.fps_min;
      results_.fps_median = last.fps_median;
    }
    results_.bytes_per_second =
        results_.measured_s > 0 ? static_cast<double>(results_.bytes) / results_.measured_s : 0;
    const double wall = results_.measured_s;
    if (wall > 0) {
      results_.cpu_tester_percent = 100.0 * cpu_self_s_ / wall;
      results_.cpu_server_percent = o_.server_pid > 0 ? 100.0 * cpu_server_s_ / wall : -1.0;
    }
    results_.cpu_machine_percent = cpu_total_ > 0 ? 100.0 * cpu_busy_ / cpu_total_ : 0;
    for (const auto& [why, n] : errors_by_reason_) results_.errors_by_reason.emplace_back(why, n);
  }

  LoadOptions o_;
  ClientUrl url_;
  asio::io_context io_;
  asio::steady_timer ticker_, pump_;
  Status fatal_;
  bool stopping_ = false, measuring_ = false, publishers_started_ = false;
  Clock::time_point start_, last_second_, phase_at_ = Clock::now();
  Phase phase_ = Phase::kConnecting;
  int target_ = 0, connected_ = 0, ever_subscribed_ = 0;
  std::vector<std::shared_ptr<Viewer>> viewers_;
  std::vector<std::shared_ptr<Publisher>> publishers_;
  std::vector<TimedSampleText> samples_;
  std::vector<protocol::ClockSample> clock_;
  std::int64_t offset_us_ = 0;
  LoadSecond second_;
  LatencyHistogram second_latency_, step_latency_;
  std::uint64_t step_dropped_ = 0;
  std::uint64_t first_seq_ = 0, last_seq_ = 0;
  Clock::time_point first_seq_at_, last_seq_at_;
  std::vector<double> fps_;
  CpuMark cpu_begin_;
  double cpu_self_s_ = 0, cpu_server_s_ = 0, cpu_busy_ = 0, cpu_total_ = 0;
  std::map<std::string, std::uint64_t> errors_by_reason_;
  LoadResults results_;
};

}  // namespace

StatusOr<LoadResults> RunLoad(const LoadOptions& options) {
  if (options.streams.empty()) return InvalidArgument("--stream: at least one stream name");
  if (options.viewers < 1) return InvalidArgument("--viewers: at least 1");
  if (options.seconds <= 0 && options.ramp <= 0) return InvalidArgument("--seconds: more than 0");
  HANDCAST_ASSIGN_OR_RETURN(ClientUrl url, ParseClientUrl(options.url));
  url.ca_file = options.ca_file;
  LoadRun run(options, url);
  return run.Go();
}

}  // namespace handcast
