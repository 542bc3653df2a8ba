#include "rig/builtin_finger.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace handcast {
namespace {

constexpr float kStubZ = 0.020f;
constexpr float kMcpZ = 0.0f, kPipZ = -0.045f, kDipZ = -0.070f, kTipZ = -0.090f;
constexpr float kCapRadius = 0.0075f;  // the rounded tip: a quarter ellipse this long

// Half-width of the finger (x) at height z, before the tip cap; tapers 10.5 -> 7.5 mm.
float HalfWidth(float z) {
  struct Knot {
    float z, r;
  };
  constexpr Knot kKnots[] = {{kStubZ, 0.0105f},
                             {kMcpZ, 0.0105f},
                             {kPipZ, 0.0090f},
                             {kDipZ, 0.0080f},
                             {kTipZ + kCapRadius, 0.0075f}};
  if (z >= kKnots[0].z) return kKnots[0].r;
  for (std::size_t i = 1; i < std::size(kKnots); ++i) {
    if (z >= kKnots[i].z) {
      const float t = (kKnots[i - 1].z - z) / (kKnots[i - 1].z - kKnots[i].z);
      return kKnots[i - 1].r + t * (kKnots[i].r - kKnots[i - 1].r);
    }
  }
  return kKnots[std::size(kKnots) - 1].r;
}

}  // namespace

Rig MakeBuiltinFinger(const BuiltinFingerOptions& o) {
  Rig rig;
  rig.name = "builtin-finger";
  rig.source = "builtin:finger";
  const int seg = std::max(o.segments, 6);
  const float spacing = std::clamp(o.ring_spacing_m, 0.0005f, 0.01f);

  // Ring heights: uniform along the body, then denser toward the pole across the cap so the
  // tip stays round.
  std::vector<float> ring_z;
  const float cap_start = kTipZ + kCapRadius;
  const int body = static_cast<int>(std::ceil((kStubZ - cap_start) / spacing));
  for (int i = 0; i <= body; ++i)
    ring_z.push_back(kStubZ -
                     (kStubZ - cap_start) * static_cast<float>(i) / static_cast<float>(body));
  const int cap_rings = std::max(
      3, static_cast<int>(std::ceil(kCapRadius * std::numbers::pi_v<float> / 2 / spacing)));
  std::vector<float> ring_scale(ring_z.size(), 1.0f);
  for (int i = 1; i < cap_rings; ++i) {
    const float a =
        static_cast<float>(i) / static_cast<float>(cap_rings) * std::numbers::pi_v<float> / 2;
    ring_z.push_back(cap_start - kCapRadius * std::sin(a));
    ring_scale.push_back(std::cos(a));
  }

  TriangleMesh& m = rig.mesh;
  // Base centre, rings, tip pole.
  m.positions_m.emplace_back(0.0f, 0.0f, kStubZ);
  for (std::size_t r = 0; r < ring_z.size(); ++r) {
    const float z = ring_z[r];
    const float rx = HalfWidth(std::max(z, cap_start)) * ring_scale[r];
    const float ry = 0.85f * rx;  // a finger is a little flatter than round
    for (int s = 0; s < seg; ++s) {
      const float phi =
          2.0f * std::numbers::pi_v<float> * static_cast<float>(s) / static_cast<float>(seg);
      // The palm side (-y) is a little fuller than the back, as on a real finger.
      const float y = std::sin(phi) * ry * (std::sin(phi) < 0.0f ? 1.08f : 1.0f);
      m.positions_m.emplace_back(rx * std::cos(phi), y, z);
    }
  }
  const auto tip_index = static_cast<std::uint32_t>(m.positions_m.size());
  m.positions_m.emplace_back(0.0f, 0.0f, kTipZ);

  auto ring_vertex = [&](std::size_t r, int s) {
    return static_cast<std::uint32_t>(1 + r * static_cast<std::size_t>(seg) +
                                      static_cast<std::size_t>((s + seg) % seg));
  };
  // Outward orientation: looking from outside, CCW. The finger runs toward -z; with phi
  // increasing from +x toward +y, (ring r, s) -> (r, s+1) -> (r+1, s) is counter-clockwise seen
  // from outside.
  for (int s = 0; s < seg; ++s)  // base cap faces +z
    m.indices.insert(m.indices.end(), {0u, ring_vertex(0, s), ring_vertex(0, s + 1)});
  for (std::size_t r = 0; r + 1 < ring_z.size(); ++r)
    for (int s = 0; s < seg; ++s) {
      const std::uint32_t a = ring_vertex(r, s), b = ring_vertex(r, s + 1);
      const std::uint32_t c = ring_vertex(r + 1, s), d = ring_vertex(r + 1, s + 1);
      m.indices.insert(m.indices.end(), {a, c, b, b, c, d});
    }
  const std::size_t last = ring_z.size() - 1;
  for (int s = 0; s < seg; ++s)
    m.indices.insert(m.indices.end(), {ring_vertex(last, s), tip_index, ring_vertex(last, s + 1)});
  m.normals.resize(m.positions_m.size());
  ComputeVertexNormals(m.positions_m, m.indices, m.normals);

  Skeleton& sk = rig.skeleton;
  sk.names = {"wrist",
              "index-finger-metacarpal",
              "index-finger-phalanx-proximal",
              "index-finger-phalanx-intermediate",
              "index-finger-phalanx-distal",
              "index-finger-tip"};
  sk.parents = {-1, 0, 1, 2, 3, 4};
  const float z[] = {0.075f, 0.070f, kMcpZ, kPipZ, kDipZ, kTipZ};
  for (float zj : z)
    sk.bind_world.push_back(RigidTransform(glm::quat(1, 0, 0, 0), {0.0f, 0.0f, zj}));
  const Status st = sk.Finalize();
  assert(st.ok());
  (void)st;
  rig.limits.assign(sk.names.size(), JointLimitsDeg{});
  rig.SetAxesForEveryJoint(rig.axes);  // one finger: no palm to derive frames from
  rig.default_weights = WeightSource::kHeat;
  return rig;
}

}  // namespace handcast
