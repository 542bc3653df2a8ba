#include "source/sample_log.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <nlohmann/json.hpp>

#include "core/file_io.h"
#include "core/json.h"

namespace handcast {
namespace {

double SteadyNowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string UtcNowIso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string Where(const std::string& what, std::int64_t line) {
  return what + ":" + std::to_string(line);
}

StatusOr<SampleLogHeader> ParseHeader(std::string_view line, const std::string& what) {
  const std::string where = Where(what, 1);
  const std::string expected =
      "expected a handcast-log header {\"format\": \"handcast-log\", \"version\": 1, \"rig\": ...}";
  auto doc = ParseJson(line, where);
  if (!doc.ok()) return ParseError(doc.status().message() + " (" + expected + ")");
  if (!doc->is_object()) return InvalidArgument(where + ": " + expected);
  const auto format = doc->find("format");
  if (format == doc->end() || !format->is_string() || *format != "handcast-log")
    return InvalidArgument(where + ": format: " + expected);
  const auto version = doc->find("version");
  if (version == doc->end() || !version->is_number_integer())
    return InvalidArgument(where + ": version: expected an integer (1)");
  SampleLogHeader h;
  const std::int64_t v = version->get<std::int64_t>();
  if (v < 1)
    return InvalidArgument(where + ": version: " + std::to_string(v) + " is not a version");
  if (v > kSampleLogVersion)
    return Unsupported(where + ": version " + std::to_string(v) +
                       " is newer than this program reads (" + std::to_string(kSampleLogVersion) +
                       ")");
  h.version = static_cast<int>(v);
  const auto rig = doc->find("rig");
  if (rig == doc->end() || !rig->is_string())
    return InvalidArgument(where + ": rig: expected the rig's name (a string)");
  h.rig = rig->get<std::string>();
  if (const auto created = doc->find("created"); created != doc->end()) {
    if (!created->is_string())
      return InvalidArgument(where + ": created: expected an ISO 8601 time (a string)");
    h.created = created->get<std::string>();
  }
  if (const auto rate = doc->find("rate_hz"); rate != doc->end()) {
    if (!rate->is_number() || !std::isfinite(rate->get<double>()) || rate->get<double>() < 0.0)
      return InvalidArgument(where + ": rate_hz: expected a number >= 0");
    h.rate_hz = rate->get<double>();
  }
  return h;
}

bool IsBlank(std::string_view s) {
  for (char c : s)
    if (c != ' ' && c != '\t' && c != '\r') return false;
  return true;
}

}  // namespace

std::string SampleLogHeaderLine(const SampleLogHeader& header) {
  nlohmann::ordered_json h;
  h["format"] = "handcast-log";
  h["version"] = header.version;
  h["rig"] = header.rig;
  h["created"] = header.created;
  h["rate_hz"] = header.rate_hz;
  return h.dump();
}

StatusOr<std::unique_ptr<SampleLogWriter>> SampleLogWriter::Create(
    const std::string& path, const Rig& rig, double rate_hz,
    const SampleLogWriterOptions& options) {
  if (!std::isfinite(rate_hz) || rate_hz < 0.0)
    return InvalidArgument(path + ": rate_hz must be a number >= 0");
  if (!(options.sync_interval_s >= 0.0))
    return InvalidArgument(path + ": sync_interval_s must be >= 0");
  const int flags =
      O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | (options.overwrite ? O_TRUNC : O_EXCL);
  const int fd = ::open(path.c_str(), flags, 0644);
  if (fd < 0) {
    const int err = errno;
    if (err == EEXIST)
      return InvalidArgument(path + ": exists already (a log is never overwritten unless asked)");
    return IoError(path + ": cannot create: " + std::strerror(err));
  }
  std::unique_ptr<SampleLogWriter> w(new SampleLogWriter());
  w->path_ = path;
  w->fd_ = fd;
  w->skeleton_ = rig.skeleton;
  w->options_ = options;
  SampleLogHeader header;
  header.rig = rig.name;
  header.created = UtcNowIso8601();
  header.rate_hz = rate_hz;
  HANDCAST_RETURN_IF_ERROR(w->WriteAll(SampleLogHeaderLine(header) + "\n"));
  HANDCAST_RETURN_IF_ERROR(w->Sync());
  return w;
}

SampleLogWriter::~SampleLogWriter() { (void)Close(); }

Status SampleLogWriter::WriteAll(std::string_view bytes) {
  // One write(2) for the whole record; the loop only finishes a short write (signal, full disk).
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd_, bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      failed_ = IoError(path_ + ": write failed: " + std::strerror(errno));
      return failed_;
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return Status::Ok();
}

Status SampleLogWriter::Sync() {
  if (::fdatasync(fd_) != 0 && errno != EINVAL && errno != EROFS) {
    failed_ = IoError(path_ + ": fdatasync failed: " + std::strerror(errno));
    return failed_;
  }
  last_sync_s_ = SteadyNowS();
  return Status::Ok();
}

Status SampleLogWriter::Append(const JointSample& sample) {
  if (!failed_.ok()) return failed_;
  if (fd_ < 0) return InvalidArgument(path_ + ": the log is closed");
  if (sample.angles_rad.size() != static_cast<std::size_t>(skeleton_.joint_count()))
    return InvalidArgument(path_ + ": sample has " + std::to_string(sample.angles_rad.size()) +
                           " joints, the rig " + std::to_string(skeleton_.joint_count()));
  if (!std::isfinite(sample.t_s)) return InvalidArgument(path_ + ": sample t is not finite");
  if (records_ == 0) first_t_s_ = sample.t_s;
  if (records_ > 0 && sample.t_s < last_t_s_)
    return InvalidArgument(path_ + ": sample t " + std::to_string(sample.t_s) +
                           " is before the previous " + std::to_string(last_t_s_));
  JointSample rebased = sample;  // JointSampleToJson reads t from the sample
  if (options_.rebase_time) rebased.t_s = sample.t_s - first_t_s_;
  std::string line = JointSampleToJson(rebased, skeleton_).dump();
  line.push_back('\n');
  if (line.size() > kMaxSampleLogLineBytes)
    return InvalidArgument(path_ + ": record of " + std::to_string(line.size()) +
                           " bytes exceeds the line limit");
  HANDCAST_RETURN_IF_ERROR(WriteAll(line));
  last_t_s_ = sample.t_s;
  ++records_;
  if (options_.sync == LogSyncPolicy::kEveryRecord ||
      (options_.sync == LogSyncPolicy::kPeriodic &&
       SteadyNowS() - last_sync_s_ >= options_.sync_interval_s)) {
    HANDCAST_RETURN_IF_ERROR(Sync());
  }
  return Status::Ok();
}

Status SampleLogWriter::Close() {
  if (fd_ < 0) return failed_;
  Status s = failed_.ok() ? Sync() : failed_;
  if (::close(fd_) != 0 && s.ok()) s = IoError(path_ + ": close failed: " + std::strerror(errno));
  fd_ = -1;
  return s;
}

StatusOr<SampleLog> ParseSampleLog(std::string_view bytes, const std::string& what, const Rig& rig,
                                   const SampleLogReadOptions& options) {
  SampleLog log;
  if (bytes.empty())
    return InvalidArgument(what + ":1: empty file (expected a handcast-log header)");
  std::size_t pos = 0;
  std::int64_t line_no = 0;
  bool have_header = false;
  double last_t = 0.0;
  while (pos < bytes.size()) {
    ++line_no;
    const std::size_t nl = bytes.find('\n', pos);
    if (nl == std::string_view::npos) {
      // No newline: a record cut short. Whitespace alone is a harmless tail.
      const std::string_view tail = bytes.substr(pos);
      if (IsBlank(tail)) break;
      if (!have_header)
        return InvalidArgument(Where(what, line_no) +
                               ": truncated header (the file ends before its first newline)");
      log.truncated = true;
      log.truncated_line = line_no;
      log.dropped_bytes = tail.size();
      break;
    }
    std::string_view line = bytes.substr(pos, nl - pos);
    pos = nl + 1;
    if (line.size() + 1 > kMaxSampleLogLineBytes)
      return InvalidArgument(Where(what, line_no) + ": line of " + std::to_string(line.size()) +
                             " bytes exceeds the limit of " +
                             std::to_string(kMaxSampleLogLineBytes));
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (!have_header) {
      HANDCAST_ASSIGN_OR_RETURN(log.header, ParseHeader(line, what));
      have_header = true;
      continue;
    }
    if (IsBlank(line)) continue;
    const std::string where = Where(what, line_no);
    auto doc = ParseJson(line, where);
    if (!doc.ok()) return doc.status();
    if (doc->is_object() && !doc->contains("t"))
      return InvalidArgument(where + ": t: missing (seconds from the start)");
    SampleParseReport report;
    auto sample = ParseJointSampleJson(*doc, rig, options.parse, &report);
    if (!sample.ok()) return sample.status().WithContext(where);
    if (sample->t_s < 0.0)
      return InvalidArgument(where + ": t: " + std::to_string(sample->t_s) + " is negative");
    if (!log.samples.empty() && sample->t_s < last_t)
      return InvalidArgument(where + ": t: " + std::to_string(sample->t_s) +
                             " is before the previous line's " + std::to_string(last_t));
    last_t = sample->t_s;
    log.clamped += report.clamped;
    log.samples.push_back(std::move(sample).value());
  }
  if (!have_header) return InvalidArgument(what + ":1: expected a handcast-log header");
  return log;
}

StatusOr<SampleLog> ReadSampleLog(const std::string& path, const Rig& rig,
                                  const SampleLogReadOptions& options) {
  HANDCAST_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path, options.max_file_bytes));
  return ParseSampleLog(bytes, path, rig, options);
}

}  // namespace handcast
