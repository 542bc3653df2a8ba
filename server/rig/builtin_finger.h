// `builtin:finger`: a procedurally generated coarse index finger, the seed report's test case.
// Metres. Bind frames have identity rotation: the finger points along world -Z, the back of the
// finger is +Y and the palm side -Y (the WebXR joint convention: bones along local -Z, back of
// the hand local +Y). Joints are named like the WebXR index finger. Closed, manifold surface;
// no artist weights (heat weights only).
//
//   wrist z=+0.075, metacarpal z=+0.070, MCP (phalanx-proximal) z=0, PIP (intermediate)
//   z=-0.045, DIP (distal) z=-0.070, tip z=-0.090; the mesh starts at a metacarpal stub z=+0.02.
#pragma once

#include "rig/rig.h"

namespace handcast {

struct BuiltinFingerOptions {
  float ring_spacing_m = 0.002f;  // distance between cross-section rings along the finger
  int segments = 24;              // vertices around a ring
};

Rig MakeBuiltinFinger(const BuiltinFingerOptions& options = {});

}  // namespace handcast
