// The seed report's test case end to end: the builtin finger, heat weights, DQS with the PIP
// flexed, the stretch field and wrinkle curves at the PIP (palmar and dorsal) and the DIP,
// bound on the coarse welded mesh (level 0: no subdivision needed here).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>

#include "mesh/weld.h"
#include "pose/forward_kinematics.h"
#include "rig/builtin_finger.h"
#include "skin/skinning_job.h"
#include "support/assets.h"
#include "weights/bone_heat.h"
#include "wrinkle/stretch_field.h"
#include "wrinkle/wrinkle_binding.h"
#include "wrinkle/wrinkle_curves.h"
#include "wrinkle/wrinkle_job.h"

namespace handcast {
namespace {

constexpr float kPipZ = -0.045f;

// Roughly the builtin finger's cross-section (builtin_finger.cpp): half-width 10.5 mm at the
// MCP tapering to 9 mm at the PIP and 8 mm at the DIP, 0.85 as deep, the palm side 8% fuller.
// The points need not lie on the surface: binding snaps them.
glm::vec3 OnFinger(float z, float phi_deg) {
  const float rx = z > kPipZ ? 0.0105f + (0.009f - 0.0105f) * (z / kPipZ)
                             : 0.009f + (0.008f - 0.009f) * ((z - kPipZ) / (-0.070f - kPipZ));
  const float phi = glm::radians(phi_deg);
  const float ry = 0.85f * rx * (std::sin(phi) < 0.0f ? 1.08f : 1.0f);
  return {rx * std::cos(phi), ry * std::sin(phi), z};
}

nlohmann::json Curve(const std::string& name, const std::string& side, float z, float phi0,
                     float phi1) {
  nlohmann::json points = nlohmann::json::array();
  for (int i = 0; i <= 8; ++i) {
    const glm::vec3 p = OnFinger(z, phi0 + (phi1 - phi0) * static_cast<float>(i) / 8);
    points.push_back({p.x, p.y, p.z});
  }
  return {{"name", name}, {"side", side}, {"points", points}};
}

// Two palmar creases 4 mm apart around the PIP (their 4 mm widths overlap, so the Wires blend
// matters), one dorsal over the PIP, one palmar at the DIP (which stays straight here).
std::string CurveFile() {
  nlohmann::json doc = {
      {"format", "handcast-wrinkle-curves"},
      {"version", 1},
      {"rig", "finger"},
      {"units", "m"},
      {"defaults", {{"width_m", 0.004}, {"max_height_m", 0.0012}, {"r_min_m", 0.0006}}},
      {"curves",
       {Curve("pip-palmar-proximal", "palmar", kPipZ + 0.002f, 210, 330),
        Curve("pip-palmar-distal", "palmar", kPipZ - 0.002f, 210, 330),
        Curve("pip-dorsal", "dorsal", kPipZ, 30, 150),
        Curve("dip-palmar", "palmar", -0.070f, 210, 330)}}};
  return doc.dump();
}
enum CurveId { kPalmarProximal, kPalmarDistal, kDorsal, kDipPalmar };

struct Frame {
  std::vector<glm::vec3> skinned, normals, wrinkled;
  std::vector<float> heights, compression;
  std::vector<float> curve_stretch, curve_height_m;
};

class FingerWrinkles : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    s_ = new Shared;
    Shared& s = *s_;
    s.rig = MakeBuiltinFinger();
    s.welded = WeldByPosition(s.rig.mesh);
    auto w = ComputeBoneHeatWeights(s.rig.mesh, s.rig.skeleton);
    ASSERT_TRUE(w.ok()) << w.status().ToString();
    s.weights = std::move(w).value();
    auto field = StretchField::Create(s.welded.mesh.positions_m, s.welded.mesh.indices);
    ASSERT_TRUE(field.ok()) << field.status().ToString();
    s.field = std::move(field).value();
    auto curves = ParseWrinkleCurves(CurveFile(), "finger-test.json");
    ASSERT_TRUE(curves.ok()) << curves.status().ToString();
    auto binding = BindWrinkleCurves(s.welded.mesh.positions_m, s.welded.mesh.indices, *curves);
    ASSERT_TRUE(binding.ok()) << binding.status().ToString();
    s.binding = std::move(binding).value();
    s.context.Prepare(s.binding);
  }
  static void TearDownTestSuite() { delete s_; }

  static const TriangleMesh& Surface() { return s_->welded.mesh; }
  static glm::vec3 Rest(std::size_t v) { return Surface().positions_m[v]; }

  // Pose → DQS → welded surface → normals → stretch field → wrinkles.
  // `binding`: another binding on the same surface (default: the test's own curves).
  static Frame Run(float pip_flex_deg, const WrinkleBinding* binding = nullptr) {
    Shared& s = *s_;
    const WrinkleBinding& bound = binding ? *binding : s.binding;
    WrinkleContext local;
    local.Prepare(bound);
    WrinkleContext& context = binding ? local : s.context;
    const Skeleton& sk = s.rig.skeleton;
    JointSample sample = JointSample::Bind(sk.joint_count());
    sample.angles_rad[static_cast<std::size_t>(sk.Find("index-finger-phalanx-intermediate"))].x =
        glm::radians(pip_flex_deg);
    std::vector<glm::mat4> posed(static_cast<std::size_t>(sk.joint_count())), skin(posed.size());
    PoseJob pose{&sk, s.rig.joint_axes, &sample, posed, skin};
    EXPECT_TRUE(pose.Validate().ok());
    pose.Run();

    const std::size_t na = s.rig.mesh.vertex_count();
    std::vector<glm::vec3> asset(na);
    std::vector<float> scratch(SkinningJob::ScratchFloats(skin.size()));
    SkinningJob job;
    job.skin_transforms = skin;
    job.joint_scratch = scratch;
    job.joints = s.weights.joints;
    job.weights = s.weights.weights;
    job.in_positions = s.rig.mesh.positions_m;
    job.out_positions = asset;
    EXPECT_TRUE(job.Validate().ok()) << job.Validate().ToString();
    job.Run();

    Frame f;
    const std::size_t nv = Surface().vertex_count();
    f.skinned.resize(nv);
    for (std::size_t v = 0; v < nv; ++v) f.skinned[v] = asset[s.welded.vertex_from_welded[v]];
    f.normals.resize(nv);
    ComputeVertexNormals(f.skinned, Surface().indices, f.normals);
    std::vector<SymmetricTensor2> tensors(s.field.triangle_count());
    f.compression.resize(nv);
    std::vector<float> triangle_compression(s.field.triangle_count());
    StretchFieldJob stretch{&s.field, f.skinned,     tensors, {},
                            {},       f.compression, {},      triangle_compression};
    EXPECT_TRUE(stretch.Validate().ok());
    stretch.Run();

    if (s.subset_stretch) {  // what a frame without a compression map computes
      std::fill(tensors.begin(), tensors.end(), SymmetricTensor2{0.0f, 0.0f, 0.0f});
      StretchFieldJob part{&s.field, f.skinned, tensors, {}, {}, {}, bound.measure_triangle_set,
                           {}};
      EXPECT_TRUE(part.Validate().ok());
      part.Run();
    }

    f.wrinkled.resize(nv);
    f.heights.resize(nv);
    WrinkleJob wrinkle;
    wrinkle.binding = &bound;
    wrinkle.triangle_tensor = tensors;
    wrinkle.in_positions_m = f.skinned;
    wrinkle.in_normals = f.normals;
    wrinkle.out_positions_m = f.wrinkled;
    wrinkle.out_heights_m = f.heights;
    wrinkle.context = &context;
    EXPECT_TRUE(wrinkle.Validate().ok()) << wrinkle.Validate().ToString();
    wrinkle.Run();
    f.curve_stretch = context.curve_stretch;
    f.curve_height_m = context.curve_height_m;
    return f;
  }

  struct Shared {
    Rig rig;
    WeldedMesh welded;
    SkinWeights weights;
    StretchField field;
    WrinkleBinding binding;
    WrinkleContext context;
    bool subset_stretch = false;
  };
  static Shared* s_;
};
FingerWrinkles::Shared* FingerWrinkles::s_ = nullptr;

TEST_F(FingerWrinkles, BindingCoversTheCreases) {
  const WrinkleBinding& b = s_->binding;
  ASSERT_EQ(b.curve_count(), 4u);
  for (const auto& c : b.curves) {
    EXPECT_GT(c.bound_vertex_count, 20u) << c.name;
    EXPECT_GT(c.measure_triangle_count, 10u) << c.name;
    EXPECT_LT(c.max_snap_distance_m, 0.001f) << c.name;  // the drawn points are near the skin
  }
  // Bound vertices lie within the width of their curve, on the right side of the finger.
  for (std::size_t i = 0; i < b.bound_vertices.size(); ++i)
    for (std::uint32_t e = b.bound_offsets[i]; e < b.bound_offsets[i + 1]; ++e) {
      const glm::vec3 p = Rest(b.bound_vertices[i]);
      const bool palmar = b.curves[b.entry_curves[e]].side == WrinkleSide::kPalmar;
      EXPECT_LT(palmar ? p.y : -p.y, 0.001f) << b.bound_vertices[i];
      EXPECT_LT(b.entry_distances_m[e], 0.004f);
    }
}

TEST_F(FingerWrinkles, BindPoseIsExactlyUnchanged) {
  const Frame f = Run(0.0f);
  EXPECT_EQ(std::memcmp(f.wrinkled.data(), f.skinned.data(), f.skinned.size() * sizeof(glm::vec3)),
            0);
  for (float h : f.curve_height_m) EXPECT_EQ(h, 0.0f);
  for (float h : f.heights) EXPECT_EQ(h, 0.0f);
  for (float c : f.compression) EXPECT_LT(c, 1e-5f);
}

TEST_F(FingerWrinkles, FlexedPipWrinklesThePalmNotTheBack) {
  const Frame f = Run(90.0f);
  std::printf("PIP 90°: curve stretch across / height (mm):");
  for (std::size_t c = 0; c < f.curve_stretch.size(); ++c)
    std::printf("  %s %.3f / %.3f", s_->binding.curves[c].name.c_str(), f.curve_stretch[c],
                1e3f * f.curve_height_m[c]);
  std::printf("\n");

  // The palm side of the PIP is compressed across its creases, the back stretched.
  EXPECT_LT(f.curve_stretch[kPalmarProximal], 0.95f);
  EXPECT_LT(f.curve_stretch[kPalmarDistal], 0.95f);
  EXPECT_GE(f.curve_stretch[kDorsal], 1.0f);
  EXPECT_EQ(f.curve_height_m[kDorsal], 0.0f);
  EXPECT_NEAR(f.curve_stretch[kDipPalmar], 1.0f, 0.01f);  // the DIP is straight
  EXPECT_EQ(f.curve_height_m[kDipPalmar], 0.0f);

  float palmar_max = 0.0f;
  for (std::size_t v = 0; v < f.skinned.size(); ++v) {
    const glm::vec3 p = Rest(v);
    const glm::vec3 d = f.wrinkled[v] - f.skinned[v];
    const float len = glm::length(d);
    if (std::abs(p.z - kPipZ) < 0.003f && p.y < 0.0f) palmar_max = std::max(palmar_max, len);
    // Outward along the deformed normal.
    EXPECT_NEAR(glm::dot(d, f.normals[v]), len, 1e-7f) << v;
    // Nothing on the back, the tip, the DIP or the metacarpal stub.
    if (p.y > 0.002f || p.z < -0.060f || p.z > -0.030f) {
      EXPECT_LT(len, 1e-6f) << "vertex " << v << " at " << p.x << ", " << p.y << ", " << p.z;
      EXPECT_EQ(len, 0.0f);
    }
  }
  // A ~18 mm wide finger: a crease fold of 0.1–1.5 mm (the cap is 1.2 mm).
  std::printf("PIP 90°: largest palmar displacement at the crease %.3f mm\n", 1e3f * palmar_max);
  EXPECT_GT(palmar_max, 0.0001f);
  EXPECT_LT(palmar_max, 0.0015f);

  // The compression map (for viewers) shows the palm of the PIP, not its back or the tip.
  float palm_comp = 0.0f, back_comp = 0.0f, tip_comp = 0.0f;
  for (std::size_t v = 0; v < f.skinned.size(); ++v) {
    const glm::vec3 p = Rest(v);
    if (std::abs(p.z - kPipZ) < 0.003f && p.y < -0.005f)
      palm_comp = std::max(palm_comp, f.compression[v]);
    if (std::abs(p.z - kPipZ) < 0.003f && p.y > 0.005f)
      back_comp = std::max(back_comp, f.compression[v]);
    if (p.z < -0.075f) tip_comp = std::max(tip_comp, f.compression[v]);
  }
  std::printf("PIP 90°: max vertex compression palm %.3f back %.3f tip %.3f\n", palm_comp,
              back_comp, tip_comp);
  EXPECT_GT(palm_comp, 0.1f);
  EXPECT_LT(back_comp, 0.05f);
  EXPECT_LT(tip_comp, 1e-4f);
}

TEST_F(FingerWrinkles, MeasuredSubsetGivesTheSameWrinkles) {
  // The job reads only measure_triangle_set: computing just those tensors (the rest zeroed, so
  // a stray read would show) gives bit-identical output.
  const Frame full = Run(75.0f);
  s_->subset_stretch = true;
  const Frame part = Run(75.0f);
  s_->subset_stretch = false;
  EXPECT_EQ(std::memcmp(full.wrinkled.data(), part.wrinkled.data(),
                        full.wrinkled.size() * sizeof(glm::vec3)),
            0);
  EXPECT_EQ(full.curve_height_m, part.curve_height_m);
  EXPECT_LT(s_->binding.measure_triangle_set.size(), Surface().triangle_count() / 4);
}

// The repository's curve file for the finger (configs/wrinkles/finger.json, placed in Blender by
// scripts/make-wrinkle-curves.sh): it loads, binds, and wrinkles only the flexed joint's palm.
TEST_F(FingerWrinkles, ShippedCurveFileWrinklesTheFlexedJoint) {
  const std::string path = std::string(HANDCAST_SOURCE_DIR) + "/configs/wrinkles/finger.json";
  auto curves = LoadWrinkleCurves(path);
  HANDCAST_REQUIRE_ASSET(curves.ok() || curves.status().code() != StatusCode::kNotFound,
                         path << " not present");
  ASSERT_TRUE(curves.ok()) << curves.status().ToString();
  auto binding = BindWrinkleCurves(Surface().positions_m, Surface().indices, *curves);
  ASSERT_TRUE(binding.ok()) << binding.status().ToString();
  const Frame rest = Run(0.0f, &*binding);
  EXPECT_EQ(std::memcmp(rest.wrinkled.data(), rest.skinned.data(),
                        rest.skinned.size() * sizeof(glm::vec3)),
            0);
  const Frame f = Run(90.0f, &*binding);
  int pip_palmar = 0;
  for (std::size_t c = 0; c < binding->curve_count(); ++c) {
    const WrinkleBinding::Curve& curve = binding->curves[c];
    const WrinkleCurve& source = curves->curves[c];
    EXPECT_GT(curve.bound_vertex_count, 10u) << curve.name;
    const bool at_pip = source.joint == "index-finger-phalanx-intermediate";
    if (at_pip && curve.side == WrinkleSide::kPalmar) {
      ++pip_palmar;
      EXPECT_GT(f.curve_height_m[c], 0.0001f) << curve.name;
      EXPECT_LE(f.curve_height_m[c], source.max_height_m) << curve.name;
    } else {
      EXPECT_EQ(f.curve_height_m[c], 0.0f) << curve.name << ": stretch " << f.curve_stretch[c];
    }
  }
  EXPECT_GE(pip_palmar, 1);
}

TEST_F(FingerWrinkles, WrinklesGrowWithoutPopping) {
  // 60° → 61°: no vertex's wrinkle height changes by more than 0.05 mm.
  const Frame a = Run(60.0f), b = Run(61.0f);
  float worst = 0.0f;
  for (std::size_t v = 0; v < a.heights.size(); ++v)
    worst = std::max(worst, std::abs(a.heights[v] - b.heights[v]));
  std::printf("PIP 60°→61°: largest height change %.4f mm\n", 1e3f * worst);
  EXPECT_LT(worst, 0.00005f);

  // The whole range in 1° steps: heights of the palmar creases never fall as the PIP flexes
  // further (within float noise) and never jump. The steepest part is the end of the slack ramp,
  // where h rises at (l0/4)·sqrt(1.5/onset) = 2 mm · 7.07 per unit of compression; λ falls by
  // ≈ 0.0071 per degree here, so ≈ 0.10 mm per degree at most.
  std::vector<float> prev = Run(0.0f).curve_height_m;
  // A slight bend stays within the skin's slack (3% compression): no fold at all.
  const Frame slight = Run(3.0f);
  for (float h : slight.heights) EXPECT_EQ(h, 0.0f);
  float worst_step = 0.0f;
  for (int deg = 1; deg <= 110; ++deg) {
    const Frame f = Run(static_cast<float>(deg));
    for (int c : {kPalmarProximal, kPalmarDistal}) {
      EXPECT_GE(f.curve_height_m[static_cast<std::size_t>(c)],
                prev[static_cast<std::size_t>(c)] - 1e-6f)
          << deg << "°";
      worst_step = std::max(worst_step, std::abs(f.curve_height_m[static_cast<std::size_t>(c)] -
                                                 prev[static_cast<std::size_t>(c)]));
    }
    if (std::getenv("HANDCAST_WRINKLE_SWEEP"))
      std::printf("%3d°  λ %.4f %.4f  h %.4f %.4f mm\n", deg, f.curve_stretch[0],
                  f.curve_stretch[1], 1e3f * f.curve_height_m[0], 1e3f * f.curve_height_m[1]);
    prev = f.curve_height_m;
  }
  std::printf("PIP 0°→110° in 1° steps: largest curve height step %.4f mm\n", 1e3f * worst_step);
  EXPECT_LT(worst_step, 0.00012f);
}

}  // namespace
}  // namespace handcast
