// COLLADA and FBX rigs through assimp (rig/assimp_loader.h), on a small COLLADA written here: a
// two-joint skinned quad modelled in centimetres (<unit meter="0.01">) loads in metres with its
// joints, hierarchy and weights; a file with no skinned mesh, with a non-finite position or that
// is not COLLADA/FBX at all is refused with a message naming the file. The Blender-made hands
// are tested end to end in tests/blender/imported_rigs_test.cpp.
#include "rig/assimp_loader.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <glm/geometric.hpp>
#include <string>

#include "rig/rig_config.h"
#include "support/shell.h"

namespace handcast {
namespace {

// A quad 1 x 10 cm along +Y, its lower half on joint "root", its upper half on "tip" (5 cm up).
std::string Quad(const std::string& positions, bool skinned, bool twice = false) {
  const std::string instance =
      skinned
          ? R"(<instance_controller url="#skin"><skeleton>#root</skeleton></instance_controller>)"
          : R"(<instance_geometry url="#quad"/>)";
  return R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="centimeter" meter="0.01"/><up_axis>Y_UP</up_axis></asset>
  <library_geometries>
    <geometry id="quad" name="quad"><mesh>
      <source id="quad-pos">
        <float_array id="quad-pos-array" count="12">)" +
         positions + R"(</float_array>
        <technique_common><accessor source="#quad-pos-array" count="4" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
        </accessor></technique_common>
      </source>
      <vertices id="quad-verts"><input semantic="POSITION" source="#quad-pos"/></vertices>
      <triangles count="2"><input semantic="VERTEX" source="#quad-verts" offset="0"/><p>0 1 2 0 2 3</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_controllers>
    <controller id="skin"><skin source="#quad">
      <bind_shape_matrix>1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</bind_shape_matrix>
      <source id="skin-joints"><Name_array id="skin-joints-array" count="2">root tip</Name_array>
        <technique_common><accessor source="#skin-joints-array" count="2" stride="1"><param name="JOINT" type="name"/></accessor></technique_common></source>
      <source id="skin-binds"><float_array id="skin-binds-array" count="32">1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 1 0 0 0 0 1 0 -5 0 0 1 0 0 0 0 1</float_array>
        <technique_common><accessor source="#skin-binds-array" count="2" stride="16"><param name="TRANSFORM" type="float4x4"/></accessor></technique_common></source>
      <source id="skin-weights"><float_array id="skin-weights-array" count="1">1</float_array>
        <technique_common><accessor source="#skin-weights-array" count="1" stride="1"><param name="WEIGHT" type="float"/></accessor></technique_common></source>
      <joints><input semantic="JOINT" source="#skin-joints"/><input semantic="INV_BIND_MATRIX" source="#skin-binds"/></joints>
      <vertex_weights count="4"><input semantic="JOINT" source="#skin-joints" offset="0"/><input semantic="WEIGHT" source="#skin-weights" offset="1"/>
        <vcount>1 1 1 1</vcount><v>0 0 0 0 1 0 1 0</v></vertex_weights>
    </skin></controller>
  </library_controllers>
  <library_visual_scenes>
    <visual_scene id="scene">
      <node id="root" name="root" sid="root" type="JOINT"><matrix sid="transform">1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</matrix>
        <node id="tip" name="tip" sid="tip" type="JOINT"><matrix sid="transform">1 0 0 0 0 1 0 5 0 0 1 0 0 0 0 1</matrix></node>
      </node>
      <node id="quadnode" name="quadnode" type="NODE">)" +
         instance + R"(</node>)" +
         (twice ? R"(<node id="again" name="again" type="NODE">)" + instance + "</node>" : "") +
         R"(
    </visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
)";
}

const std::string kPositions = "0 0 0 1 0 0 1 10 0 0 10 0";

std::string Write(const std::string& name, const std::string& text) {
  const std::string path = testing::TempPath(name);
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

TEST(AssimpLoader, TakesDaeAndFbxByExtension) {
  EXPECT_TRUE(IsAssimpRigPath("hand.dae"));
  EXPECT_TRUE(IsAssimpRigPath("dir/Hand.FBX"));
  EXPECT_FALSE(IsAssimpRigPath("hand.glb"));
  EXPECT_FALSE(IsAssimpRigPath("hand.dae.json"));
}

TEST(AssimpLoader, ACentimetreColladaRigLoadsInMetresWithItsJointsAndWeights) {
  const std::string path = Write("quad.dae", Quad(kPositions, true));
  auto rig = LoadRig(path);  // by extension, as a rig JSON's asset or --rig would
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  const Rig& r = rig->rig;
  EXPECT_NEAR(r.scene_scale, 0.01, 1e-9);
  ASSERT_EQ(r.skeleton.joint_count(), 2);
  EXPECT_EQ(r.skeleton.names[0], "root");
  EXPECT_EQ(r.skeleton.names[1], "tip");
  EXPECT_EQ(r.skeleton.parents[1], 0);
  EXPECT_NEAR(r.skeleton.bind_world[1][3].y, 0.05f, 1e-6f);
  ASSERT_EQ(r.mesh.vertex_count(), 4u);
  EXPECT_EQ(r.mesh.indices.size(), 6u);
  float top = 0.0f;
  for (const auto& p : r.mesh.positions_m) top = std::max(top, p.y);
  EXPECT_NEAR(top, 0.10f, 1e-6f);
  ASSERT_TRUE(r.artist_weights.has_value());
  for (std::size_t v = 0; v < 4; ++v) {
    // The upper vertices (y = 10 cm) are on "tip".
    const int want = r.mesh.positions_m[v].y > 0.05f ? 1 : 0;
    EXPECT_EQ(r.artist_weights->joints[v * kMaxInfluences], want) << v;
    EXPECT_FLOAT_EQ(r.artist_weights->weights[v * kMaxInfluences], 1.0f) << v;
  }
}

TEST(AssimpLoader, OfTwoSkinnedMeshesOneIsLoaded) {
  // The one with the most vertices (here a tie: the first); the other is named in a warning.
  const std::string path = Write("twice.dae", Quad(kPositions, true, true));
  auto rig = LoadAssimpRig(path);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_EQ(rig->mesh.vertex_count(), 4u);
  EXPECT_EQ(rig->skeleton.joint_count(), 2);
}

TEST(AssimpLoader, NoSkinnedMeshIsRefusedSayingSo) {
  const std::string path = Write("static.dae", Quad(kPositions, false));
  auto rig = LoadAssimpRig(path);
  ASSERT_FALSE(rig.ok());
  EXPECT_NE(rig.status().message().find("no skinned mesh"), std::string::npos)
      << rig.status().ToString();
  EXPECT_NE(rig.status().message().find(path), std::string::npos);
}

TEST(AssimpLoader, NonFiniteOrUnreadableFilesAreRefusedNamingTheFile) {
  for (const auto& [name, text] :
       {std::pair<std::string, std::string>{"nan.dae", Quad("0 0 0 1 0 0 nan 10 0 0 10 0", true)},
        {"inf.dae", Quad("0 0 0 1 0 0 1 inf 0 0 10 0", true)},
        {"garbage.fbx", "this is not an FBX file"},
        {"garbage.dae", "<COLLADA>"}}) {
    const std::string path = Write(name, text);
    auto rig = LoadAssimpRig(path);
    ASSERT_FALSE(rig.ok()) << name;
    EXPECT_NE(rig.status().message().find(path), std::string::npos) << rig.status().ToString();
    if (name.ends_with(".dae") && name != "garbage.dae") {
      EXPECT_NE(rig.status().message().find("vertex 2 has a non-finite position"),
                std::string::npos)
          << rig.status().ToString();
    }
  }
  auto missing = LoadAssimpRig(testing::TempPath("missing.fbx"));
  EXPECT_FALSE(missing.ok());
}

TEST(AssimpLoader, ARigJsonNamesACollada) {
  Write("quad-rig.dae", Quad(kPositions, true));
  const std::string json = Write("quad-rig.json", R"({"format": "handcast-rig", "version": 1,
      "asset": "quad-rig.dae", "limits_deg": {"tip": {"flex": [-10, 90]}}})");
  auto rig = LoadRig(json);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_FLOAT_EQ(rig->rig.limits[1].max.x, 90.0f);
  const std::string webxr = Write("quad-webxr.json", R"({"format": "handcast-rig", "version": 1,
      "asset": "quad-rig.dae", "joint_naming": "webxr"})");
  auto refused = LoadRig(webxr);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("joint_naming"), std::string::npos)
      << refused.status().ToString();
}

}  // namespace
}  // namespace handcast
