// A rig: the mesh to deform, its skeleton, skin weights and the per-rig parameters.
//
// Weights are stored as exactly kMaxInfluences per vertex in two parallel arrays (joint indices
// and weights, 4 * vertex_count each); unused slots have weight 0 and joint 0. Weights of a
// vertex sum to 1.
#pragma once

#include <array>
#include <cstdint>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>
#include <optional>
#include <string>
#include <vector>

#include "mesh/triangle_mesh.h"
#include "rig/skeleton.h"

namespace handcast {

inline constexpr int kMaxInfluences = 4;

struct SkinWeights {
  std::vector<std::uint16_t> joints;  // kMaxInfluences per vertex
  std::vector<float> weights;         // kMaxInfluences per vertex, sum 1

  std::size_t vertex_count() const { return weights.size() / kMaxInfluences; }
};

// The joint-local axes that the three angles of a sample turn about (unit vectors in a joint's
// bind-local frame; Rig::joint_axes has one per joint, rig/joint_frames.h derives them).
// Right-hand rule: a positive angle turns counter-clockwise looking down the axis. Chosen so that
// positive flexion bends toward the palm.
struct JointAxes {
  glm::vec3 flex{-1.0f, 0.0f, 0.0f};
  glm::vec3 abduction{0.0f, 1.0f, 0.0f};
  glm::vec3 twist{0.0f, 0.0f, -1.0f};
};

// Per-joint angle range in degrees [min, max] for flex, abduction, twist.
struct JointLimitsDeg {
  glm::vec3 min{-180.0f, -180.0f, -180.0f};
  glm::vec3 max{180.0f, 180.0f, 180.0f};
};

enum class WeightSource { kArtist, kHeat };

struct Rig {
  std::string name;
  std::string source;  // where it came from: a path or "builtin:finger"
  TriangleMesh mesh;   // rest pose == bind pose, in the asset's vertex order
  Skeleton skeleton;
  // The rig-wide triple: a rig JSON's "axes", else WebXR's; what joints get when their own cannot
  // be derived (rig/joint_frames.h).
  JointAxes axes;
  // Per joint, what its angles turn about: every loader fills it (rig/joint_frames.h), a rig
  // JSON's "axes" sets every joint to that triple and "joint_axes" overrides single joints.
  std::vector<JointAxes> joint_axes;
  std::vector<JointLimitsDeg> limits;         // one per joint
  std::optional<SkinWeights> artist_weights;  // from the asset, if it has them
  WeightSource default_weights = WeightSource::kArtist;
  // The scale of the scene's transform above the skeleton (glTF nodes; assimp's nodes and FBX
  // UnitScaleFactor), applied to the mesh and the bind pose when loading (0.01 for a rig
  // modelled in centimetres under a 0.01 root; 1: none).
  double scene_scale = 1.0;

  // `axes` := `a`, and every joint's axes too.
  void SetAxesForEveryJoint(const JointAxes& a);
};

// Checks weights against a mesh and skeleton: counts, joint indices, finite, sum 1.
Status ValidateSkinWeights(const SkinWeights& weights, std::size_t vertex_count, int joint_count);

// Sorts each vertex's influences by weight, keeps the kMaxInfluences largest of `candidates`
// (joint, weight) pairs, drops weights below `min_weight` and renormalises. Returns false when
// nothing is left (all weights zero).
bool PackInfluences(std::vector<std::pair<int, float>>& candidates, float min_weight,
                    std::uint16_t* joints_out, float* weights_out);

// The one place where a loader takes a rig into the space a viewer shows it in: `scene` maps the
// asset's mesh space to metres (the nodes above the skeleton, a unit scale). Refuses a scene that
// is not finite, mirrors or is singular (naming `label`); warns when it scales unevenly. When it is
// not the identity, the mesh (positions, normals) and the bind frames go through it, the frames
// made rigid again (the scale goes into the positions), and `rig.scene_scale` is set to its
// scale. Call with the bind frames (`skeleton.bind_world`, `inverse_bind`) in mesh space, before
// `Skeleton::Finalize()`; missing normals (zero) stay zero (CompleteVertexNormals after).
Status ApplySceneTransform(const glm::dmat4& scene, const std::string& label, Rig& rig);

// A loaded mesh's normals: computed from the surface when any is missing (zero), else made unit.
void CompleteVertexNormals(TriangleMesh& mesh);

// Per vertex (joint, weight) candidates packed into SkinWeights (PackInfluences, no threshold):
// more than kMaxInfluences non-zero influences keep the largest (counted in a warning) or, with
// `prune` false, refuse the asset; a vertex with no non-zero weight is refused. `label` names the
// asset in messages.
StatusOr<SkinWeights> PackSkinWeights(std::vector<std::vector<std::pair<int, float>>>& influences,
                                      bool prune, const std::string& label);

}  // namespace handcast
