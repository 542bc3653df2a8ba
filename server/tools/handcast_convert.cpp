// handcast-convert: a LeapJS Playback recording (.json.lz, formats 0.1, 1 and 2; or its plain
// JSON) to the project's own log (handcast-log, JSON Lines; source/sample_log.h), the joint
// angles of one rig, so it replays (handcast-server "source": {"type": "log"}), edits and diffs
// as text, and loads without the Leap conversion:
//
//   handcast-convert --leap IN.json.lz --out OUT.jsonl [--rig RIG] [--hand left|right]
//                    [--mirror] [--overwrite]
//
// --rig: the rig JSON the angles are for (default: the WebXR right hand of configs/rigs).
// --hand: which Leap hand drives it (default: the rig's own side; with --mirror the other one).
// The other side's hand is refused naming both, unless --mirror: then it drives the rig as its
// mirror image across the device's x = 0 plane (source/leap_to_angles.h). The samples are exactly
// those handcast-server makes from the recording directly (source/leap_to_angles.h), with the
// recording's times (t from its first frame), so replaying the log gives the same samples as
// replaying the .lz. Frames without that hand give no sample; the count is printed. Exit status
// 0 on success, 1 with one line on stderr naming what was wrong (the file and the field).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "rig/rig_config.h"
#include "source/leap_to_angles.h"
#include "source/sample_log.h"

#ifndef HANDCAST_SOURCE_DIR
#define HANDCAST_SOURCE_DIR "."
#endif

namespace handcast {
namespace {

struct Args {
  std::string leap, out, rig, hand;
  bool overwrite = false;
  bool mirror = false;
};

int Convert(const Args& a) {
  auto fail = [](const Status& st) {
    std::fprintf(stderr, "handcast-convert: %s\n", st.ToString().c_str());
    return 1;
  };
  auto rig = LoadRig(a.rig);
  if (!rig.ok()) return fail(rig.status());
  LeapConversionOptions options;
  if (a.hand == "left") options.hand = LeapHandType::kLeft;
  if (a.hand == "right") options.hand = LeapHandType::kRight;
  options.mirror = a.mirror;
  auto recording = LoadLeapRecording(a.leap);
  if (!recording.ok()) return fail(recording.status());
  auto converter = LeapToAngles::Create(rig->rig, options);
  if (!converter.ok()) return fail(converter.status());
  LeapConversionReport report;
  auto samples = ConvertLeapFrames(*recording, *converter, &report);
  if (!samples.ok()) return fail(samples.status().WithContext(a.leap));
  SampleLogWriterOptions wo;
  wo.rebase_time = false;  // the recording's own times: the same samples as replaying the .lz
  wo.overwrite = a.overwrite;
  wo.sync = LogSyncPolicy::kNone;
  auto writer = SampleLogWriter::Create(a.out, rig->rig, recording->frame_rate_hz, wo);
  if (!writer.ok()) return fail(writer.status());
  for (const JointSample& s : *samples) {
    const Status st = (*writer)->Append(s);
    if (!st.ok()) return fail(st);
  }
  const Status closed = (*writer)->Close();
  if (!closed.ok()) return fail(closed);
  std::printf(
      "handcast-convert: %s (format %s, %d frames, %d skipped) -> %s: %zu samples of the %s hand%s "
      "for rig %s "
      "(%d frames without it, %d angles clamped)\n",
      a.leap.c_str(), recording->format_version.c_str(), report.frames, recording->skipped_frames,
      a.out.c_str(), samples->size(), LeapHandTypeName(converter->hand_type()),
      a.mirror ? " (mirrored)" : "", rig->rig.name.c_str(), report.without_hand, report.clamped);
  return 0;
}

}  // namespace
}  // namespace handcast

int main(int argc, char** argv) {
  handcast::Args a;
  a.rig = std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json";
  CLI::App app{
      "handcast-convert: a LeapJS Playback recording (.json.lz) to a handcast log (JSON Lines of "
      "joint angles)"};
  app.add_option("--leap", a.leap, "LeapJS Playback recording (.json.lz, formats 0.1, 1, 2)")
      ->required();
  app.add_option("--out,-o", a.out, "handcast log to write (.jsonl)")->required();
  app.add_option("--rig", a.rig, "rig JSON the angles are for (default: the WebXR right hand)");
  app.add_option("--hand", a.hand, "Leap hand that drives the rig (default: the rig's side)")
      ->check(CLI::IsMember({"left", "right"}));
  app.add_flag("--mirror", a.mirror,
               "drive the rig with the other side's Leap hand, mirrored across the device's x = 0 "
               "plane (a left hand for a right rig)");
  app.add_flag("--overwrite", a.overwrite,
               "replace OUT if it exists (otherwise an existing file is refused)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return handcast::Convert(a);
}
