#include "app/server_config.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numbers>

#include "core/file_io.h"
#include "core/json.h"
#include "core/text.h"
#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "source/sample_log.h"

namespace handcast {
namespace {

std::string Resolve(const std::string& base_dir, const std::string& p) {
  if (p.empty() || p.rfind("builtin:", 0) == 0 || std::filesystem::path(p).is_absolute() ||
      base_dir.empty())
    return p;
  return (std::filesystem::path(base_dir) / p).lexically_normal().string();
}

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}
  Status Fail(const std::string& field, const std::string& expected) const {
    return Invalid(field, "expected " + expected);
  }
  Status Invalid(const std::string& field, const std::string& what) const {
    return InvalidArgument(file_ + ": " + field + ": " + what);
  }
  template <typename T>
  Status Get(const nlohmann::json& obj, const char* key, const std::string& field, T& out) const {
    if (!obj.contains(key)) return Status::Ok();
    const auto& v = obj[key];
    if constexpr (std::is_same_v<T, bool>) {
      if (!v.is_boolean()) return Fail(field + "." + key, "true or false");
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!v.is_string()) return Fail(field + "." + key, "a string");
    } else if constexpr (std::is_integral_v<T>) {
      if (!v.is_number_integer()) return Fail(field + "." + key, "an integer");
    } else {
      if (!v.is_number() || !std::isfinite(v.get<double>()))
        return Fail(field + "." + key, "a finite number");
    }
    out = v.get<T>();
    return Status::Ok();
  }
  Status Only(const nlohmann::json& obj, const std::string& field,
              std::initializer_list<const char*> keys) const {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      bool known = false;
      for (const char* k : keys) known = known || it.key() == k;
      if (!known && it.key() != "comment")
        return InvalidArgument(file_ + ": " + field + ": unknown field '" + it.key() + "'");
    }
    return Status::Ok();
  }

 private:
  std::string file_;
};

// A slow curl and release of the finger, for the builtin finger's demo stream: needs no file.
std::vector<JointSample> FlexCycle(const Rig& rig, double seconds) {
  std::vector<JointSample> out;
  const int steps = static_cast<int>(seconds * 60.0);
  for (int i = 0; i <= steps; ++i) {
    JointSample s = JointSample::Bind(rig.skeleton.joint_count());
    s.t_s = seconds * i / steps;
    const double phase = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * i / steps);  // 0 → 1 → 0
    auto set = [&](const char* joint, double deg) {
      const int j = rig.skeleton.Find(joint);
      if (j >= 0)
        s.angles_rad[static_cast<std::size_t>(j)].x =
            static_cast<float>(deg * phase * std::numbers::pi / 180.0);
    };
    set("index-finger-phalanx-proximal", 45.0);
    set("index-finger-phalanx-intermediate", 90.0);
    set("index-finger-phalanx-distal", 50.0);
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace

ServerConfig DefaultServerConfig(const std::string& configs_dir) {
  ServerConfig c;
  c.net.static_root = Resolve(configs_dir, "../clients/web/dist");
  if (!std::filesystem::exists(c.net.static_root)) c.net.static_root.clear();
  StreamConfig hand;
  hand.settings.name = "hand";
  hand.settings.rig = Resolve(configs_dir, "rigs/webxr-right.json");
  hand.source_type = "leap";
  hand.source_path = Resolve(
      configs_dir, "../node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz");
  hand.settings.lod_levels = {0, 1, 2};
  StreamConfig finger;
  finger.settings.name = "finger";
  finger.settings.rig = Resolve(configs_dir, "rigs/finger.json");
  finger.source_type = "flex-cycle";
  finger.settings.lod_levels = {0, 1, 2};
  c.streams = {hand, finger};
  return c;
}

Status CheckExposure(const NetOptions& net, bool allow_insecure) {
  if (net.tls.enabled() || allow_insecure) return Status::Ok();
  if (IsLoopbackAddress(net.bind_address)) return Status::Ok();
  return InvalidArgument(
      "refusing to listen on " + net.bind_address +
      " without TLS: tokens and streams would cross the network in plain text. Give a "
      "certificate (--tls-cert FILE --tls-key FILE, or \"tls\" in the config), bind a loopback "
      "address (127.0.0.1), or pass --allow-insecure (e.g. behind a TLS-terminating proxy)");
}

StatusOr<ServerConfig> LoadServerConfig(const std::string& path) {
  HANDCAST_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, 4u << 20));
  return ParseServerConfig(text, path);
}

StatusOr<ServerConfig> ParseServerConfig(std::string_view text, const std::string& path) {
  HANDCAST_ASSIGN_OR_RETURN(nlohmann::json doc, ParseJson(text, path));
  const Reader r(path);
  if (!doc.is_object()) return r.Fail("(top level)", "a JSON object");
  if (!doc.contains("format") || doc["format"] != "handcast-server")
    return r.Fail("format", "\"handcast-server\"");
  if (!doc.contains("version") || doc["version"] != 1) return r.Fail("version", "1");
  HANDCAST_RETURN_IF_ERROR(r.Only(
      doc, "(top level)",
      {"format", "version", "listen", "tls", "security", "static_root", "cache_dir", "streams",
       "tick_threads", "clamp_to_limits", "recordings_dir", "publisher_timeout_s"}));
  const std::string base = std::filesystem::path(path).parent_path().string();
  ServerConfig c;
  c.path = path;
  if (doc.contains("listen")) {
    const auto& l = doc["listen"];
    if (!l.is_object()) return r.Fail("listen", "an object");
    HANDCAST_RETURN_IF_ERROR(r.Only(l, "listen", {"address", "port", "tcp_port"}));
    HANDCAST_RETURN_IF_ERROR(r.Get(l, "address", "listen", c.net.bind_address));
    int port = c.net.http_port, tcp = c.net.tcp_port;
    HANDCAST_RETURN_IF_ERROR(r.Get(l, "port", "listen", port));
    HANDCAST_RETURN_IF_ERROR(r.Get(l, "tcp_port", "listen", tcp));
    if (port < 0 || port > 65535) return r.Fail("listen.port", "0..65535");
    if (tcp < 0 || tcp > 65535) return r.Fail("listen.tcp_port", "0..65535");
    c.net.http_port = static_cast<std::uint16_t>(port);
    c.net.tcp_port = static_cast<std::uint16_t>(tcp);
  }
  if (doc.contains("tls")) {
    const auto& t = doc["tls"];
    if (!t.is_object()) return r.Fail("tls", "an object {\"cert\": FILE, \"key\": FILE}");
    HANDCAST_RETURN_IF_ERROR(r.Only(t, "tls", {"cert", "key", "handshake_timeout_s"}));
    HANDCAST_RETURN_IF_ERROR(r.Get(t, "cert", "tls", c.net.tls.cert_file));
    HANDCAST_RETURN_IF_ERROR(r.Get(t, "key", "tls", c.net.tls.key_file));
    if (c.net.tls.cert_file.empty() || c.net.tls.key_file.empty())
      return r.Fail("tls", "both \"cert\" and \"key\" (PEM files)");
    c.net.tls.cert_file = Resolve(base, c.net.tls.cert_file);
    c.net.tls.key_file = Resolve(base, c.net.tls.key_file);
    double timeout_s = static_cast<double>(c.net.handshake_timeout.count()) / 1000.0;
    HANDCAST_RETURN_IF_ERROR(r.Get(t, "handshake_timeout_s", "tls", timeout_s));
    if (!(timeout_s >= 0.1 && timeout_s <= 60.0))
      return r.Fail("tls.handshake_timeout_s", "0.1 .. 60 seconds");
    c.net.handshake_timeout = std::chrono::milliseconds(static_cast<int>(timeout_s * 1000.0));
  }
  if (doc.contains("security")) {
    const auto& s = doc["security"];
    if (!s.is_object()) return r.Fail("security", "an object");
    HANDCAST_RETURN_IF_ERROR(r.Only(s, "security",
                                    {"token", "token_env", "token_for_viewing", "allowed_origins",
                                     "max_connections_per_address"}));
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "token", "security", c.hub.token));
    std::string env;
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "token_env", "security", env));
    if (!env.empty())
      if (const char* v = std::getenv(env.c_str())) c.hub.token = v;
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "token_for_viewing", "security", c.hub.token_for_viewing));
    if (s.contains("allowed_origins")) {
      if (!s["allowed_origins"].is_array())
        return r.Fail("security.allowed_origins", "an array of strings");
      for (const auto& o : s["allowed_origins"]) {
        if (!o.is_string()) return r.Fail("security.allowed_origins", "an array of strings");
        c.net.allowed_origins.push_back(o.get<std::string>());
      }
    }
    int per = static_cast<int>(c.net.max_connections_per_address);
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "max_connections_per_address", "security", per));
    if (per < 1) return r.Fail("security.max_connections_per_address", "a positive integer");
    c.net.max_connections_per_address = static_cast<std::size_t>(per);
  }
  std::string static_root;
  HANDCAST_RETURN_IF_ERROR(r.Get(doc, "static_root", "(top level)", static_root));
  if (!static_root.empty()) c.net.static_root = Resolve(base, static_root);
  HANDCAST_RETURN_IF_ERROR(r.Get(doc, "cache_dir", "(top level)", c.cache_dir));
  HANDCAST_RETURN_IF_ERROR(r.Get(doc, "tick_threads", "(top level)", c.hub.tick_threads));
  HANDCAST_RETURN_IF_ERROR(r.Get(doc, "clamp_to_limits", "(top level)", c.hub.clamp_to_limits));
  HANDCAST_RETURN_IF_ERROR(r.Get(doc, "recordings_dir", "(top level)", c.hub.recordings_dir));
  if (!c.hub.recordings_dir.empty()) c.hub.recordings_dir = Resolve(base, c.hub.recordings_dir);
  HANDCAST_RETURN_IF_ERROR(
      r.Get(doc, "publisher_timeout_s", "(top level)", c.hub.publisher_timeout_s));
  if (!(c.hub.publisher_timeout_s >= 0.0 && c.hub.publisher_timeout_s <= 86400.0))
    return r.Fail("publisher_timeout_s", "0 (hold forever) .. 86400 seconds");
  if (!doc.contains("streams") || !doc["streams"].is_array() || doc["streams"].empty())
    return r.Fail("streams", "a non-empty array of streams");
  for (std::size_t i = 0; i < doc["streams"].size(); ++i) {
    const auto& s = doc["streams"][i];
    const std::string f = "streams[" + std::to_string(i) + "]";
    if (!s.is_object()) return r.Fail(f, "an object");
    HANDCAST_RETURN_IF_ERROR(
        r.Only(s, f,
               {"name", "rig", "source", "loop", "speed", "rate_hz", "lods", "wrinkles", "stretch",
                "keyframe_interval", "position_bits", "delta_format", "record", "codec", "bound_m",
                "pose_checks", "mirror"}));
    StreamConfig sc;
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "name", f, sc.settings.name));
    if (sc.settings.name.empty() || sc.settings.name.size() > 128)
      return r.Fail(f + ".name", "a name of 1..128 bytes");
    // Names go into logs, URLs and /metrics labels: no control characters (the metrics writer
    // escapes '"' and '\', which stay allowed).
    if (const std::string fault = ControlCharacterFault(sc.settings.name); !fault.empty())
      return r.Invalid(f + ".name", fault);
    for (const auto& other : c.streams)
      if (other.settings.name == sc.settings.name)
        return r.Fail(f + ".name",
                      "a name no other stream has ('" + sc.settings.name + "' repeats)");
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "rig", f, sc.settings.rig));
    if (sc.settings.rig.empty()) return r.Fail(f + ".rig", "a rig JSON, a .glb or builtin:finger");
    sc.settings.rig = Resolve(base, sc.settings.rig);
    if (!s.contains("source") || !s["source"].is_object())
      return r.Fail(f + ".source", "an object with a \"type\"");
    const auto& src = s["source"];
    HANDCAST_RETURN_IF_ERROR(r.Only(src, f + ".source", {"type", "path", "seconds"}));
    HANDCAST_RETURN_IF_ERROR(r.Get(src, "type", f + ".source", sc.source_type));
    if (sc.source_type != "leap" && sc.source_type != "log" && sc.source_type != "flex-cycle" &&
        sc.source_type != "live")
      return r.Fail(f + ".source.type", "\"leap\", \"log\", \"flex-cycle\" or \"live\"");
    HANDCAST_RETURN_IF_ERROR(r.Get(src, "path", f + ".source", sc.source_path));
    if ((sc.source_type == "leap" || sc.source_type == "log") && sc.source_path.empty())
      return r.Fail(f + ".source.path", "the recording's path");
    sc.source_path = Resolve(base, sc.source_path);
    HANDCAST_RETURN_IF_ERROR(r.Get(src, "seconds", f + ".source", sc.flex_cycle_s));
    if (!(sc.flex_cycle_s > 0.1 && sc.flex_cycle_s < 3600))
      return r.Fail(f + ".source.seconds", "0.1..3600");
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "loop", f, sc.settings.replay_loop));
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "speed", f, sc.settings.replay_speed));
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "rate_hz", f, sc.settings.rate_hz));
    if (!(sc.settings.rate_hz >= 1 && sc.settings.rate_hz <= 1000))
      return r.Fail(f + ".rate_hz", "1..1000");
    if (s.contains("lods")) {
      if (!s["lods"].is_array() || s["lods"].empty() || s["lods"].size() > 8)
        return r.Fail(f + ".lods", "an array of 1..8 subdivision levels");
      sc.settings.lod_levels.clear();
      for (const auto& l : s["lods"]) {
        if (!l.is_number_integer() || l.get<int>() < 0 || l.get<int>() > 3)
          return r.Fail(f + ".lods", "subdivision levels 0..3");
        sc.settings.lod_levels.push_back(l.get<int>());
      }
    }
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "wrinkles", f, sc.settings.wrinkles));
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "stretch", f, sc.settings.stretch));
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "keyframe_interval", f, sc.settings.keyframe_interval));
    if (sc.settings.keyframe_interval < 1)
      return r.Fail(f + ".keyframe_interval", "a positive number of ticks");
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "position_bits", f, sc.settings.codec.position_bits));
    if (sc.settings.codec.position_bits < 8 || sc.settings.codec.position_bits > 20)
      return r.Fail(f + ".position_bits", "8..20");
    // Per-frame updates between keyframes (server/codec/frame_codec.h): from_keyframe (default),
    // positions or from_previous.
    std::string delta_format;
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "delta_format", f, delta_format));
    if (delta_format == "positions")
      sc.settings.codec.delta_format = DeltaFormat::kPositions;
    else if (delta_format == "from_previous")
      sc.settings.codec.delta_format = DeltaFormat::kFromPrevious;
    else if (delta_format == "from_keyframe")
      sc.settings.codec.delta_format = DeltaFormat::kFromKeyframe;
    else if (!delta_format.empty())
      return r.Fail(f + ".delta_format", "\"from_keyframe\", \"positions\" or \"from_previous\"");
    // "codec": {"root_frames": true, "box": {"origin_m": [x, y, z], "range_m": r}}: root frames
    // (the mesh about the hand's root, the root in each FRAME; the box about the root), or
    // absolute frames quantised on the box (a bounded region of the publisher's space).
    if (s.contains("codec")) {
      const auto& cj = s["codec"];
      const std::string cf = f + ".codec";
      if (!cj.is_object()) return r.Fail(cf, "an object");
      HANDCAST_RETURN_IF_ERROR(r.Only(cj, cf, {"root_frames", "box"}));
      HANDCAST_RETURN_IF_ERROR(r.Get(cj, "root_frames", cf, sc.settings.codec.root_frames));
      if (cj.contains("box")) {
        const auto& b = cj["box"];
        const std::string bf = cf + ".box";
        if (!b.is_object())
          return r.Fail(bf, "an object {\"origin_m\": [x, y, z], \"range_m\": r}");
        HANDCAST_RETURN_IF_ERROR(r.Only(b, bf, {"origin_m", "range_m"}));
        if (!b.contains("origin_m") || !b["origin_m"].is_array() || b["origin_m"].size() != 3)
          return r.Fail(bf + ".origin_m", "3 numbers (metres)");
        for (int k = 0; k < 3; ++k) {
          const auto& v = b["origin_m"][static_cast<std::size_t>(k)];
          if (!v.is_number() || !std::isfinite(v.get<double>()) || std::fabs(v.get<double>()) > 1e5)
            return r.Fail(bf + ".origin_m", "3 finite numbers within 100 km");
          sc.settings.codec.box.origin_m[k] = v.get<float>();
        }
        double range = 0.0;
        HANDCAST_RETURN_IF_ERROR(r.Get(b, "range_m", bf, range));
        if (!(range >= 1e-3 && range <= 1e4)) return r.Fail(bf + ".range_m", "0.001..10000 metres");
        sc.settings.codec.box.range_m = static_cast<float>(range);
      }
    }
    // Joint poses: positions beyond +-bound_m per axis are refused; "pose_checks": false turns
    // the semantic checks (handedness, joint order, frames, bound) off.
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "bound_m", f, sc.settings.pose_checks.bound_m));
    if (!(sc.settings.pose_checks.bound_m >= 0.5f && sc.settings.pose_checks.bound_m <= 1e5f))
      return r.Fail(f + ".bound_m", "0.5..100000 metres");
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "pose_checks", f, sc.settings.pose_checks.semantic));
    // The other hand than the rig's, mirrored (Leap frames and recordings, joint poses).
    bool mirror = false;
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "mirror", f, mirror));
    if (mirror && sc.source_type != "leap" && sc.source_type != "live")
      return r.Fail(f + ".mirror",
                    "false for a " + sc.source_type +
                        " source (mirror takes the other hand of a leap or live source)");
    sc.settings.pose_checks.mirror = mirror;
    sc.settings.leap.mirror = mirror;
    sc.settings.live = sc.source_type == "live";
    HANDCAST_RETURN_IF_ERROR(r.Get(s, "record", f, sc.settings.record_path));
    if (!sc.settings.record_path.empty() && !sc.settings.live)
      return r.Fail(f + ".record", "a live stream (only live streams are recorded)");
    sc.settings.record_path = Resolve(base, sc.settings.record_path);
    c.streams.push_back(std::move(sc));
  }
  return c;
}

StatusOr<std::vector<std::unique_ptr<Stream>>> CreateStreams(const ServerConfig& config) {
  std::vector<std::unique_ptr<Stream>> out;
  std::uint32_t next_id = 1;
  for (const StreamConfig& sc : config.streams) {
    StreamSettings settings = sc.settings;
    const std::string where = "stream '" + settings.name + "'";
    if (sc.source_type != "live") {
      auto rig = LoadRig(settings.rig);
      if (!rig.ok()) return rig.status().WithContext(where);
      std::vector<JointSample> samples;
      if (sc.source_type == "leap") {
        LeapConversionReport report;
        auto converted = ConvertLeapRecording(sc.source_path, rig->rig, settings.leap, &report);
        if (!converted.ok()) return converted.status().WithContext(where);
        // The conversion clamps to the rig's limits (counted in the report): told once, at
        // load, or refused as a sample outside the limits is without clamp_to_limits.
        if (report.clamped > 0 && !config.hub.clamp_to_limits)
          return InvalidArgument(where + ": " + sc.source_path + ": its " +
                                 std::to_string(report.converted) + " samples need " +
                                 std::to_string(report.clamped) + " joint angles outside rig '" +
                                 rig->rig.name + "''s limits (clamp_to_limits is false)");
        if (report.clamped > 0)
          spdlog::warn("{}: {}: {} joint angles of its {} samples clamped to rig '{}''s limits",
                       where, sc.source_path, report.clamped, report.converted, rig->rig.name);
        samples = std::move(converted).value();
      } else if (sc.source_type == "log") {
        auto log = ReadSampleLog(sc.source_path, rig->rig);
        if (!log.ok()) return log.status().WithContext(where);
        if (log->truncated)
          spdlog::warn("{}: {} ends in a partial record at line {}; replaying the {} whole ones",
                       where, sc.source_path, log->truncated_line, log->samples.size());
        samples = std::move(log->samples);
      } else {
        const Skeleton& sk = rig->rig.skeleton;
        if (sk.Find("index-finger-phalanx-proximal") < 0 &&
            sk.Find("index-finger-phalanx-intermediate") < 0 &&
            sk.Find("index-finger-phalanx-distal") < 0)
          return InvalidArgument(where + ": flex-cycle curls the index finger, and rig '" +
                                 rig->rig.name +
                                 "' has no joint playing index-finger-phalanx-proximal, "
                                 "-intermediate or -distal (handcast-rig inspect shows the roles)");
        samples = FlexCycle(rig->rig, sc.flex_cycle_s);
      }
      if (samples.empty())
        return InvalidArgument(where + ": " + sc.source_path + " holds no samples");
      settings.replay_samples =
          std::make_shared<const std::vector<JointSample>>(std::move(samples));
      settings.replay_origin = sc.source_type == "flex-cycle" ? "flex-cycle" : sc.source_path;
    }
    auto stream = Stream::Create(next_id++, settings, config.cache_dir);
    if (!stream.ok()) return stream.status();
    out.push_back(std::move(stream).value());
  }
  return out;
}

}  // namespace handcast
