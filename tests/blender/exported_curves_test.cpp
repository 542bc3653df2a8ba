// The other half of the Blender round trip: what tests/blender/test_exporter.py exported from a
// real Blender scene (the WebXR hand imported from its .glb) loads with the C++ loader, in rig
// coordinates, and binds to the hand's refined surface.
#include <gtest/gtest.h>

#include <filesystem>

#include "mesh/weld.h"
#include "rig/rig_config.h"
#include "subdiv/loop_subdivider.h"
#include "support/assets.h"
#include "wrinkle/wrinkle_binding.h"
#include "wrinkle/wrinkle_curves.h"

namespace handcast {
namespace {

TEST(BlenderExport, LoadsWithTheCxxLoaderInRigSpace) {
  const std::string path = HANDCAST_BLENDER_EXPORTED;
  HANDCAST_REQUIRE_ASSET(path, path << " absent: the blender_exporter test did not run");
  auto curves = LoadWrinkleCurves(path);
  ASSERT_TRUE(curves.ok()) << curves.status().ToString();
  ASSERT_EQ(curves->curves.size(), 5u);
  auto rig = LoadRig(std::string(HANDCAST_SOURCE_DIR) + "/configs/rigs/webxr-right.json");
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  const auto& mesh = rig->rig.mesh;
  const WrinkleCurve* poly = nullptr;
  for (const auto& c : curves->curves) {
    if (c.name == "vertex-poly") poly = &c;
    if (c.name == "ring-bezier") {
      EXPECT_TRUE(c.closed);
      EXPECT_EQ(c.points_m.size(), 48u);
    }
    if (c.name == "props-nurbs") {
      EXPECT_EQ(c.side, WrinkleSide::kDorsal);
      EXPECT_FLOAT_EQ(c.width_m, 0.0025f);
    }
  }
  ASSERT_NE(poly, nullptr);
  // The exporter put these points on vertices 0, 137, 512, 911, 1359 of right.glb: back in rig
  // space (glTF Y-up), not Blender's Z-up.
  const std::uint32_t vertices[] = {0, 137, 512, 911, 1359};
  ASSERT_EQ(poly->points_m.size(), 5u);
  for (std::size_t i = 0; i < 5; ++i)
    EXPECT_LT(glm::distance(poly->points_m[i], mesh.positions_m[vertices[i]]), 1e-6f) << i;
  // The shipped curve file for this hand binds to its level-2 surface. The curves were placed on
  // the coarse mesh; Loop's limit surface lies inside its control mesh, up to ~0.8 mm on this
  // hand's knuckles, so snapping moves the points by less than a millimetre, far below a curve's
  // width (3-4 mm).
  auto shipped =
      LoadWrinkleCurves(std::string(HANDCAST_SOURCE_DIR) + "/configs/wrinkles/webxr-right.json");
  ASSERT_TRUE(shipped.ok()) << shipped.status().ToString();
  const WeldedMesh weld = WeldByPosition(mesh);
  auto sub = LoopSubdivider::Create(weld.mesh, 2);
  ASSERT_TRUE(sub.ok());
  std::vector<glm::vec3> fine(sub->fine_vertex_count());
  sub->Refine(weld.mesh.positions_m, fine);
  auto binding = BindWrinkleCurves(fine, sub->fine_indices(), *shipped);
  ASSERT_TRUE(binding.ok()) << binding.status().ToString();
  for (const auto& c : binding->curves) {
    EXPECT_GT(c.bound_vertex_count, 10u) << c.name;
    EXPECT_LT(c.max_snap_distance_m, 1.0e-3f) << c.name;
  }
}

}  // namespace
}  // namespace handcast
