#include "deform/deform_plan.h"

#include <chrono>

namespace handcast {
namespace {

using Clock = std::chrono::steady_clock;

double MicrosSince(Clock::time_point& t) {
  const Clock::time_point now = Clock::now();
  const double us = std::chrono::duration<double, std::micro>(now - t).count();
  t = now;
  return us;
}

}  // namespace

StatusOr<std::unique_ptr<DeformPlan>> DeformPlan::Create(const Rig& rig, const SkinWeights& weights,
                                                         const WrinkleCurveSet* curves,
                                                         const DeformOptions& options) {
  const std::size_t n = rig.mesh.vertex_count();
  HANDCAST_RETURN_IF_ERROR(
      ValidateSkinWeights(weights, n, rig.skeleton.joint_count()).WithContext(rig.name));
  if (options.subdiv_level < 0 || options.subdiv_level > LoopSubdivider::kMaxLevel)
    return InvalidArgument("subdivision level " + std::to_string(options.subdiv_level) +
                           " is outside 0.." + std::to_string(LoopSubdivider::kMaxLevel));
  if (options.skinning == SkinningMethod::kDualQuaternion && rig.skeleton.has_scale)
    return Unsupported(
        rig.name +
        ": the bind pose has scaled joints; dual quaternion skinning cannot represent "
        "scale (use linear blend skinning)");
  if (options.wrinkles && !curves)
    return InvalidArgument(rig.name + ": wrinkles are on but the rig has no wrinkle curves");

  std::unique_ptr<DeformPlan> plan(new DeformPlan());
  plan->rig_ = &rig;
  plan->options_ = options;
  plan->weld_ = WeldByPosition(rig.mesh);
  const int level = options.subdiv_level;
  const WeldedMesh& weld = plan->weld_;

  if (level == 0) {
    plan->skin_rest_positions_ = rig.mesh.positions_m;
    plan->skin_rest_normals_ = rig.mesh.normals;
    plan->skin_joints_ = weights.joints;
    plan->skin_weights_ = weights.weights;
    plan->surface_vertex_count_ = weld.mesh.vertex_count();
    plan->surface_indices_ = weld.mesh.indices;
    plan->output_vertex_count_ = n;
    plan->output_indices_ = rig.mesh.indices;
  } else {
    // Skin the welded vertices, each with the weights of its first asset vertex (seam copies
    // share their position and, in every asset we load, their weights).
    const std::size_t w = weld.mesh.vertex_count();
    plan->skin_rest_positions_ = weld.mesh.positions_m;
    plan->skin_joints_.resize(4 * w);
    plan->skin_weights_.resize(4 * w);
    for (std::size_t i = 0; i < w; ++i)
      for (std::size_t k = 0; k < 4; ++k) {
        plan->skin_joints_[4 * i + k] = weights.joints[4 * weld.vertex_from_welded[i] + k];
        plan->skin_weights_[4 * i + k] = weights.weights[4 * weld.vertex_from_welded[i] + k];
      }
    auto sub = LoopSubdivider::Create(weld.mesh, level);
    if (!sub.ok())
      return sub.status().WithContext(rig.name + ": subdivision level " + std::to_string(level));
    plan->subdivider_.emplace(std::move(sub).value());
    plan->surface_vertex_count_ = plan->subdivider_->fine_vertex_count();
    plan->surface_indices_ = plan->subdivider_->fine_indices();
    plan->output_vertex_count_ = plan->surface_vertex_count_;
    plan->output_indices_.assign(plan->surface_indices_.begin(), plan->surface_indices_.end());
  }

  if (level > 0 || options.wrinkles) {
    auto normals = VertexNormalPlan::Create(plan->surface_vertex_count_, plan->surface_indices_);
    if (!normals.ok()) return normals.status().WithContext(rig.name + ": surface normals");
    plan->surface_normals_.emplace(std::move(normals).value());
  }

  if (options.wrinkles || options.stretch_map) {
    // The rest surface the stretch field and the wrinkle binding are measured on.
    std::vector<glm::vec3> rest(plan->surface_vertex_count_);
    if (level == 0)
      rest = weld.mesh.positions_m;
    else
      plan->subdivider_->Refine(weld.mesh.positions_m, rest);
    HANDCAST_ASSIGN_OR_RETURN(StretchField field,
                              StretchField::Create(rest, plan->surface_indices_));
    plan->stretch_.emplace(std::move(field));
    if (options.wrinkles) {
      WrinkleCurveSet tuned = *curves;
      if (options.r_min_override_m >= 0.0f)
        for (auto& c : tuned.curves) c.r_min_m = options.r_min_override_m;
      auto binding = BindWrinkleCurves(rest, plan->surface_indices_, tuned);
      if (!binding.ok()) return binding.status().WithContext(rig.name + ": wrinkle curves");
      plan->binding_.emplace(std::move(binding).value());
      auto region = plan->surface_normals_->RegionOf(plan->binding_->bound_vertices);
      if (!region.ok()) return region.status().WithContext(rig.name + ": wrinkle curves");
      plan->wrinkle_region_.emplace(std::move(region).value());
    }
  }
  return plan;
}

DeformFrame DeformFrame::For(const DeformPlan& plan) {
  DeformFrame f;
  const std::size_t joints = static_cast<std::size_t>(plan.joint_count());
  f.posed_world.resize(joints);
  f.skin_transforms.resize(joints);
  f.skin_scratch.resize(SkinningJob::ScratchFloats(joints));
  const std::size_t skin_n = plan.skin_rest_positions_.size();
  f.skinned_positions.resize(skin_n);
  f.skinned_normals.resize(plan.skin_rest_normals_.size());
  const bool level0 = plan.options_.subdiv_level == 0;
  const bool surface_work = plan.stretch_.has_value();
  if (level0 && surface_work) {
    f.surface_positions.resize(plan.surface_vertex_count_);
    f.surface_normals.resize(plan.surface_vertex_count_);
  }
  if (plan.stretch_) {
    f.triangle_tensor.resize(plan.stretch_->triangle_count());
    if (plan.options_.stretch_map) {
      f.triangle_compression.resize(plan.stretch_->triangle_count());
      f.surface_compression.resize(plan.surface_vertex_count_);
      f.out_compression.resize(plan.output_vertex_count_);
    }
  }
  if (plan.surface_normals_) f.face_normals.resize(plan.surface_normals_->face_scratch_size());
  if (plan.binding_) f.wrinkle.Prepare(*plan.binding_);
  if (plan.binding_ && !level0) {
    f.plain_scratch_positions.resize(plan.output_vertex_count_);
    f.plain_scratch_normals.resize(plan.output_vertex_count_);
  }
  f.out_positions_m.resize(plan.output_vertex_count_);
  f.out_normals.resize(plan.output_vertex_count_);
  return f;
}

Status RunDeform(const DeformPlan& plan, const JointSample& sample, DeformFrame& f,
                 DeformOutputs outputs) {
  const DeformOptions& o = plan.options_;
  const Rig& rig = *plan.rig_;
  const bool level0 = o.subdiv_level == 0;
  // The wrinkle stage runs only for the wrinkled output; the plain one of a plan with wrinkles
  // is the surface before it (a copy at level ≥ 1; at level 0 the skinned asset vertices).
  const bool wrinkled = plan.binding_.has_value() && outputs.wrinkled;
  const bool copy_plain = wrinkled && outputs.plain && !level0;
  // At level 0 the welded surface serves only the stretch field and the wrinkles.
  const bool surface_work = plan.stretch_.has_value() && (wrinkled || o.stretch_map);
  Clock::time_point t = Clock::now();

  // 1. Pose: forward kinematics from the bind pose.
  PoseJob pose{&rig.skeleton, rig.joint_axes, &sample, f.posed_world, f.skin_transforms};
  HANDCAST_RETURN_IF_ERROR(pose.Validate());
  pose.Run();
  f.timings.pose_us = MicrosSince(t);

  // 2. Skin.
  SkinningJob skin;
  skin.method = o.skinning;
  skin.skin_transforms = f.skin_transforms;
  skin.joint_scratch = f.skin_scratch;
  skin.joints = plan.skin_joints_;
  skin.weights = plan.skin_weights_;
  skin.in_positions = plan.skin_rest_positions_;
  skin.in_normals = plan.skin_rest_normals_;
  skin.out_positions = f.skinned_positions;
  skin.out_normals = f.skinned_normals;
  HANDCAST_RETURN_IF_ERROR(skin.Validate());
  skin.Run();
  f.timings.skin_us = MicrosSince(t);

  // 3. Subdivide (or, at level 0, gather the welded surface when later stages need it).
  std::vector<glm::vec3>& surface_p = level0 ? f.surface_positions : f.out_positions_m;
  std::vector<glm::vec3>& surface_n = level0 ? f.surface_normals : f.out_normals;
  if (!level0) {
    plan.subdivider_->Refine(f.skinned_positions, surface_p);
  } else if (surface_work) {
    for (std::size_t w = 0; w < surface_p.size(); ++w)
      surface_p[w] = f.skinned_positions[plan.weld_.vertex_from_welded[w]];
  }
  f.timings.subdiv_us = MicrosSince(t);
  f.timings.normals_us = 0.0;
  if (plan.surface_normals_ && (!level0 || wrinkled)) {
    plan.surface_normals_->Compute(surface_p, f.face_normals, surface_n);
    f.timings.normals_us += MicrosSince(t);
  }

  // 4. Stretch field on the smooth skinned surface: all triangles when the stretch map is
  // sent, else only the ones the wrinkle curves measure.
  if (surface_work) {
    StretchFieldJob stretch;
    stretch.field = &*plan.stretch_;
    stretch.positions_m = surface_p;
    stretch.triangle_tensor = f.triangle_tensor;
    if (o.stretch_map) {
      stretch.triangle_compression = f.triangle_compression;
      stretch.vertex_compression = f.surface_compression;
    } else if (plan.binding_) {
      stretch.triangles = plan.binding_->measure_triangle_set;
    }
    HANDCAST_RETURN_IF_ERROR(stretch.Validate());
    stretch.Run();
  }
  f.timings.stretch_us = MicrosSince(t);

  // 5. Wrinkles along the deformed normals, then the normals of the wrinkled surface. The plain
  // output, when both are wanted, is the surface before them.
  if (copy_plain) {
    std::copy(surface_p.begin(), surface_p.end(), f.plain_scratch_positions.begin());
    std::copy(surface_n.begin(), surface_n.end(), f.plain_scratch_normals.begin());
  }
  if (wrinkled) {
    WrinkleJob wrinkle;
    wrinkle.binding = &*plan.binding_;
    wrinkle.params = o.wrinkle;
    wrinkle.triangle_tensor = f.triangle_tensor;
    wrinkle.in_positions_m = surface_p;
    wrinkle.in_normals = surface_n;
    wrinkle.out_positions_m = surface_p;
    wrinkle.context = &f.wrinkle;
    HANDCAST_RETURN_IF_ERROR(wrinkle.Validate());
    wrinkle.Run();
    f.timings.wrinkle_us = MicrosSince(t);
    // Only the bound vertices moved: the faces and normals around them again, the rest as the
    // first pass left them (the same floats as a whole pass).
    plan.surface_normals_->Recompute(*plan.wrinkle_region_, surface_p, f.face_normals, surface_n);
    f.timings.normals_us += MicrosSince(t);
  } else {
    f.timings.wrinkle_us = 0.0;
  }

  // 6. Level 0: back to the asset's vertices.
  if (level0) {
    const auto& welded = plan.weld_.welded_from_vertex;
    if (wrinkled) {
      for (std::size_t v = 0; v < f.out_positions_m.size(); ++v) {
        f.out_positions_m[v] = surface_p[welded[v]];
        f.out_normals[v] = surface_n[welded[v]];
      }
    } else {
      std::copy(f.skinned_positions.begin(), f.skinned_positions.end(), f.out_positions_m.begin());
      std::copy(f.skinned_normals.begin(), f.skinned_normals.end(), f.out_normals.begin());
    }
    if (o.stretch_map)
      for (std::size_t v = 0; v < f.out_compression.size(); ++v)
        f.out_compression[v] = f.surface_compression[welded[v]];
  } else if (o.stretch_map) {
    std::copy(f.surface_compression.begin(), f.surface_compression.end(),
              f.out_compression.begin());
  }
  if (!wrinkled) {
    f.plain_positions_m = f.out_positions_m;
    f.plain_normals = f.out_normals;
  } else if (level0) {
    f.plain_positions_m = f.skinned_positions;
    f.plain_normals = f.skinned_normals;
  } else if (copy_plain) {
    f.plain_positions_m = f.plain_scratch_positions;
    f.plain_normals = f.plain_scratch_normals;
  } else {
    f.plain_positions_m = {};
    f.plain_normals = {};
  }
  return Status::Ok();
}

}  // namespace handcast
