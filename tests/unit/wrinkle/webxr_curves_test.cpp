// The repository's curve files for the WebXR hands bind onto the welded hand meshes (level 0) and
// wrinkle only where a joint flexes. Skipped when the WebXR assets are not installed
// (scripts/setup.sh) or the curve files are absent (failed with HANDCAST_REQUIRE_ASSETS=1).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "mesh/weld.h"
#include "pose/forward_kinematics.h"
#include "rig/rig_config.h"
#include "skin/skinning_job.h"
#include "support/assets.h"
#include "wrinkle/stretch_field.h"
#include "wrinkle/wrinkle_binding.h"
#include "wrinkle/wrinkle_curves.h"
#include "wrinkle/wrinkle_job.h"

namespace handcast {
namespace {

class WebXrCurves : public ::testing::TestWithParam<const char*> {};

TEST_P(WebXrCurves, BindAndWrinkleOnlyTheFlexedFinger) {
  const std::string hand = GetParam();
  auto loaded = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-" + hand + ".json");
  HANDCAST_REQUIRE_ASSET(loaded.ok(), loaded.status().ToString());
  auto curves = LoadWrinkleCurves(std::string(HANDCAST_SOURCE_DIR) + "/configs/wrinkles/webxr-" +
                                  hand + ".json");
  HANDCAST_REQUIRE_ASSET(curves.ok() || curves.status().code() != StatusCode::kNotFound,
                         curves.status().ToString());
  ASSERT_TRUE(curves.ok()) << curves.status().ToString();
  const Rig& rig = loaded->rig;
  ASSERT_TRUE(rig.artist_weights.has_value());
  const WeldedMesh welded = WeldByPosition(rig.mesh);
  const TriangleMesh& surface = welded.mesh;

  auto binding = BindWrinkleCurves(surface.positions_m, surface.indices, *curves);
  ASSERT_TRUE(binding.ok()) << binding.status().ToString();
  for (const WrinkleBinding::Curve& c : binding->curves) {
    if (std::getenv("HANDCAST_WRINKLE_VERBOSE"))
      std::printf("%s: %u vertices, %u triangles, snap %.2f mm\n", c.name.c_str(),
                  c.bound_vertex_count, c.measure_triangle_count, 1e3f * c.max_snap_distance_m);
    // Level 0 of the WebXR hand is coarse (edges of several mm against 3–4 mm widths): a curve
    // binds only a handful of vertices here; the pipeline runs wrinkles on a refined level.
    EXPECT_GE(c.bound_vertex_count, 3u) << c.name;
    EXPECT_GT(c.measure_triangle_count, 0u) << c.name;
  }
  auto field = StretchField::Create(surface.positions_m, surface.indices);
  ASSERT_TRUE(field.ok());

  // Flex the index PIP by 90°, everything else in the bind pose.
  const Skeleton& sk = rig.skeleton;
  const int pip = sk.Find("index-finger-phalanx-intermediate");
  ASSERT_GE(pip, 0);
  auto run = [&](float pip_deg, WrinkleContext& context) {
    JointSample sample = JointSample::Bind(sk.joint_count());
    sample.angles_rad[static_cast<std::size_t>(pip)].x = glm::radians(pip_deg);
    std::vector<glm::mat4> posed(static_cast<std::size_t>(sk.joint_count())), skin(posed.size());
    PoseJob pose{&sk, rig.joint_axes, &sample, posed, skin};
    EXPECT_TRUE(pose.Validate().ok());
    pose.Run();
    std::vector<glm::vec3> asset(rig.mesh.vertex_count());
    std::vector<float> scratch(SkinningJob::ScratchFloats(skin.size()));
    SkinningJob job;
    job.skin_transforms = skin;
    job.joint_scratch = scratch;
    job.joints = rig.artist_weights->joints;
    job.weights = rig.artist_weights->weights;
    job.in_positions = rig.mesh.positions_m;
    job.out_positions = asset;
    EXPECT_TRUE(job.Validate().ok()) << job.Validate().ToString();
    job.Run();
    std::vector<glm::vec3> p(surface.vertex_count()), n(p.size()), out(p.size());
    for (std::size_t v = 0; v < p.size(); ++v) p[v] = asset[welded.vertex_from_welded[v]];
    ComputeVertexNormals(p, surface.indices, n);
    std::vector<SymmetricTensor2> tensors(field->triangle_count());
    StretchFieldJob stretch{&*field, p, tensors, {}, {}, {}, binding->measure_triangle_set, {}};
    EXPECT_TRUE(stretch.Validate().ok());
    stretch.Run();
    context.Prepare(*binding);
    WrinkleJob wrinkle;
    wrinkle.binding = &*binding;
    wrinkle.triangle_tensor = tensors;
    wrinkle.in_positions_m = p;
    wrinkle.in_normals = n;
    wrinkle.out_positions_m = out;
    wrinkle.context = &context;
    EXPECT_TRUE(wrinkle.Validate().ok()) << wrinkle.Validate().ToString();
    wrinkle.Run();
    return std::memcmp(out.data(), p.data(), p.size() * sizeof(glm::vec3)) == 0;
  };

  WrinkleContext context;
  EXPECT_TRUE(run(0.0f, context)) << "the bind pose must be left exactly as skinned";
  run(90.0f, context);
  int pip_palmar_wrinkled = 0;
  for (std::size_t c = 0; c < binding->curve_count(); ++c) {
    const WrinkleCurve& source = curves->curves[c];
    const bool index_pip = source.joint == "index-finger-phalanx-intermediate";
    if (index_pip && source.side == WrinkleSide::kPalmar) {
      if (context.curve_height_m[c] > 0.0001f) ++pip_palmar_wrinkled;
    } else if (index_pip || source.joint.rfind("index-", 0) != 0) {
      // The index PIP's dorsal lines are stretched; other fingers do not move.
      EXPECT_EQ(context.curve_height_m[c], 0.0f)
          << binding->curves[c].name << ": stretch across " << context.curve_stretch[c];
    }
  }
  EXPECT_GE(pip_palmar_wrinkled, 1);
}

INSTANTIATE_TEST_SUITE_P(Hands, WebXrCurves, ::testing::Values("right", "left"));

}  // namespace
}  // namespace handcast
