// The project's own log of joint samples ("handcast-log"): JSON Lines, UTF-8, one record a line.
//
//   line 1:  {"format": "handcast-log", "version": 1, "rig": "webxr-right",
//             "created": "2024-05-01T12:00:00Z", "rate_hz": 60}
//   line 2+: one canonical sample each (pose/joint_sample.h), "t" in seconds from the start of
//            the recording, not decreasing: {"t": 0.0167, "angles": {...}, "root": {...}}
//
// Header: "format", "version" and "rig" (the rig's name) are required; "created" (UTC, ISO 8601)
// and "rate_hz" (the stream's nominal tick rate, 0 for one tick per sample) are written always
// and checked when present; other header fields are ignored (later minor additions). A version
// above 1 is refused. No line may exceed kMaxSampleLogLineBytes.
//
// Writing is append-only and crash-safe by construction: every record is one write(2) of the
// whole line, newline last, to a file opened O_APPEND, so a record reaches the kernel before
// Append returns (nothing waits in a user-space buffer: a crash of the process loses nothing that
// Append reported written). Durability against power loss is the sync policy: fdatasync after
// the header and on Close always, and after records per LogSyncPolicy (default: at most every
// second, from Append; no background thread). After a failed write the writer refuses further
// records, so a partial line can only be the file's last.
//
// Reading replays up to the last whole record: bytes after the last newline are a record cut short
// (a crash in the middle of a write) and are dropped, and the log says so (`truncated`, and the
// line number). Anything else that is wrong (a bad header, a line that is not a sample, time going
// backwards, a line over the limit) is an error naming the file and the line ("rec.jsonl:7:
// angles.wrist[0]: expected a finite number"). Safe for untrusted input.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "pose/joint_sample.h"
#include "rig/rig.h"

namespace handcast {

inline constexpr int kSampleLogVersion = 1;
inline constexpr std::size_t kMaxSampleLogLineBytes = 64 * 1024;

struct SampleLogHeader {
  int version = kSampleLogVersion;
  std::string rig;
  std::string created;  // UTC, ISO 8601 ("" when a header has none)
  double rate_hz = 0.0;
};

enum class LogSyncPolicy {
  kNone,         // the kernel writes back when it likes (a process crash loses nothing)
  kPeriodic,     // fdatasync from Append when sync_interval_s has passed since the last one
  kEveryRecord,  // fdatasync after every record (slow on some disks)
};

struct SampleLogWriterOptions {
  LogSyncPolicy sync = LogSyncPolicy::kPeriodic;
  double sync_interval_s = 1.0;
  // Writes t relative to the first appended sample's t_s (so a log starts at t = 0).
  bool rebase_time = true;
  // Replace an existing file; otherwise an existing file is refused (a log is never clobbered).
  bool overwrite = false;
};

class SampleLogWriter {
 public:
  // Creates `path` and writes the header (rig = rig.name, created = now, rate_hz).
  static StatusOr<std::unique_ptr<SampleLogWriter>> Create(
      const std::string& path, const Rig& rig, double rate_hz,
      const SampleLogWriterOptions& options = {});
  ~SampleLogWriter();  // Close(), errors ignored
  SampleLogWriter(const SampleLogWriter&) = delete;
  SampleLogWriter& operator=(const SampleLogWriter&) = delete;

  // One record. The sample must have one angle triple per joint of the rig and a t_s not before
  // the previous record's.
  Status Append(const JointSample& sample);
  // fdatasync and close; later Appends fail.
  Status Close();

  const std::string& path() const { return path_; }
  std::int64_t records() const { return records_; }

 private:
  SampleLogWriter() = default;
  Status WriteAll(std::string_view bytes);
  Status Sync();

  std::string path_;
  int fd_ = -1;
  Skeleton skeleton_;
  SampleLogWriterOptions options_;
  Status failed_;
  std::int64_t records_ = 0;
  double first_t_s_ = 0.0;
  double last_t_s_ = 0.0;
  double last_sync_s_ = 0.0;  // steady clock
};

struct SampleLog {
  SampleLogHeader header;
  std::vector<JointSample> samples;
  bool truncated = false;           // the file ends in a partial record
  std::int64_t truncated_line = 0;  // its line number (1-based), when truncated
  std::size_t dropped_bytes = 0;    // its length
  int clamped = 0;                  // angles clamped to the rig's limits
};

struct SampleLogReadOptions {
  std::uint64_t max_file_bytes = std::uint64_t{1} << 30;
  SampleParseOptions parse;  // clamp (default) or refuse angles outside the limits
};

// Reads a log for `rig` (joint names are looked up in it; the header's rig name is reported, not
// enforced: a log recorded on the right hand plays on the left).
StatusOr<SampleLog> ReadSampleLog(const std::string& path, const Rig& rig,
                                  const SampleLogReadOptions& options = {});
// The same from bytes; `what` names them in messages.
StatusOr<SampleLog> ParseSampleLog(std::string_view bytes, const std::string& what, const Rig& rig,
                                   const SampleLogReadOptions& options = {});

// The header line's JSON text (no newline), as the writer writes it.
std::string SampleLogHeaderLine(const SampleLogHeader& header);

}  // namespace handcast
