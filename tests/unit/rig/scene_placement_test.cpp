// Units and placement from the glTF scene: the WebXR hand rewritten as a rig modelled in
// centimetres under a 0.01 root (how Blender and other tools export a centimetre armature), and
// placed in a room by a root node, must load as the same hand in metres, where three.js shows it.
#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>

#include "rig/gltf_loader.h"
#include "support/assets.h"
#include "support/gltf_rewrite.h"

namespace handcast {
namespace {

using test::kWebXrRightGlb;
using test::LoadGltfModel;
using test::Rewritten;

TEST(ScenePlacement, ACentimetreRigUnderAScaledRootLoadsInMetresWhereThreeJsShowsIt) {
  tinygltf::Model model;
  HANDCAST_REQUIRE_ASSET(LoadGltfModel(kWebXrRightGlb, &model),
                         kWebXrRightGlb << " (run scripts/setup.sh)");
  auto original = LoadGltfRig(kWebXrRightGlb);
  ASSERT_TRUE(original.ok()) << original.status().ToString();
  EXPECT_EQ(original->scene_scale, 1.0);

  struct Case {
    const char* what;
    double units, scale;
    glm::dvec3 t;
    glm::dquat r;
  };
  const glm::dquat turn = glm::angleAxis(glm::radians(70.0), glm::normalize(glm::dvec3(1, 2, -1)));
  for (const Case& c :
       {Case{"centimetres under a 0.01 root", 100.0, 0.01, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0)},
        Case{"millimetres under a 0.001 root", 1000.0, 0.001, glm::dvec3(0.0),
             glm::dquat(1, 0, 0, 0)},
        Case{"centimetres, placed and turned in a room", 100.0, 0.01, glm::dvec3(0.3, 1.2, -0.5),
             turn}}) {
    SCOPED_TRACE(c.what);
    const std::string bytes = Rewritten(model, c.units, c.t, c.r, c.scale);
    auto rig = LoadGltfRigFromMemory(bytes, "rewritten.glb");
    ASSERT_TRUE(rig.ok()) << rig.status().ToString();
    EXPECT_NEAR(rig->scene_scale, c.scale, 1e-6 * c.scale) << "the scale applied is reported";
    EXPECT_FALSE(rig->skeleton.has_scale) << "the bind frames are rigid again";
    // What three.js shows at rest: root · (the original hand, scaled by units · scale = 1).
    const glm::dmat4 place = glm::translate(glm::dmat4(1.0), c.t) * glm::mat4_cast(c.r);
    ASSERT_EQ(rig->mesh.vertex_count(), original->mesh.vertex_count());
    double worst = 0.0, worst_normal = 0.0;
    for (std::size_t v = 0; v < rig->mesh.vertex_count(); ++v) {
      const glm::dvec3 want = glm::dvec3(place * glm::dvec4(original->mesh.positions_m[v], 1.0));
      worst = std::max(worst, glm::distance(want, glm::dvec3(rig->mesh.positions_m[v])));
      const glm::dvec3 wn = glm::mat3_cast(c.r) * glm::dvec3(original->mesh.normals[v]);
      worst_normal = std::max(worst_normal, glm::distance(wn, glm::dvec3(rig->mesh.normals[v])));
    }
    EXPECT_LT(worst, 2e-6) << "metres";
    EXPECT_LT(worst_normal, 1e-4);
    for (int j = 0; j < original->skeleton.joint_count(); ++j) {
      const auto jj = static_cast<std::size_t>(j);
      const glm::dmat4 want = place * glm::dmat4(original->skeleton.bind_world[jj]);
      const glm::dmat4 got(rig->skeleton.bind_world[jj]);
      for (int k = 0; k < 16; ++k)
        ASSERT_NEAR(glm::value_ptr(got)[k], glm::value_ptr(want)[k], 2e-6)
            << original->skeleton.names[jj] << " element " << k;
    }
  }
}

TEST(ScenePlacement, AMirroringRootIsRefusedNamingWhy) {
  tinygltf::Model model;
  HANDCAST_REQUIRE_ASSET(LoadGltfModel(kWebXrRightGlb, &model),
                         kWebXrRightGlb << " (run scripts/setup.sh)");
  const std::string bytes = Rewritten(model, 1.0, glm::dvec3(0.0), glm::dquat(1, 0, 0, 0), -1.0);
  auto rig = LoadGltfRigFromMemory(bytes, "mirrored.glb");
  ASSERT_FALSE(rig.ok());
  EXPECT_NE(rig.status().message().find("mirrors the rig"), std::string::npos)
      << rig.status().message();
}

}  // namespace
}  // namespace handcast
