# Input sources: recorded logs (the project's JSON Lines format), Leap Motion recordings
# (LeapJS Playback .json.lz) converted to canonical joint samples, and the replay cursor that
# plays either at its own timing. Upstream of the stream module; knows nothing of the network.
handcast_module(source
  SOURCES lz_string.cpp leap_recording.cpp leap_to_angles.cpp sample_log.cpp replay.cpp
  DEPS handcast_pose)
