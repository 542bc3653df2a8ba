#include "weights/bone_visibility.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <limits>
#include <string>

namespace handcast {
namespace {

// Embree reports errors through a callback; keep the first message for the Status.
struct EmbreeErrors {
  std::string first;
};

void OnEmbreeError(void* user, RTCError code, const char* message) {
  auto* errors = static_cast<EmbreeErrors*>(user);
  if (errors->first.empty())
    errors->first = "embree error " + std::to_string(static_cast<int>(code)) + ": " +
                    (message != nullptr ? message : "(no message)");
}

// Owns a device and a committed scene of the mesh's triangles.
class SurfaceScene {
 public:
  SurfaceScene() = default;
  SurfaceScene(const SurfaceScene&) = delete;
  SurfaceScene& operator=(const SurfaceScene&) = delete;
  ~SurfaceScene() {
    if (scene_ != nullptr) rtcReleaseScene(scene_);
    if (device_ != nullptr) rtcReleaseDevice(device_);
  }

  Status Build(const TriangleMesh& mesh) {
    device_ = rtcNewDevice(nullptr);
    if (device_ == nullptr)
      return Internal("embree: cannot create a device (error " +
                      std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
    rtcSetDeviceErrorFunction(device_, &OnEmbreeError, &errors_);
    scene_ = rtcNewScene(device_);
    // Robust mode: a ray through a shared edge or vertex must not slip between the triangles,
    // or a bone outside the surface would count as visible.
    rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry geometry = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree allocates (and pads) these buffers itself.
    auto* vertices = static_cast<float*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                3 * sizeof(float), mesh.vertex_count()));
    auto* triangles = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                3 * sizeof(unsigned), mesh.triangle_count()));
    if (vertices == nullptr || triangles == nullptr) {
      rtcReleaseGeometry(geometry);
      return Internal("embree: cannot allocate geometry buffers: " + errors_.first);
    }
    std::copy_n(&mesh.positions_m[0].x, 3 * mesh.vertex_count(), vertices);
    std::copy_n(mesh.indices.data(), 3 * mesh.triangle_count(), triangles);
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(scene_, geometry);
    rtcReleaseGeometry(geometry);
    rtcCommitScene(scene_);
    if (!errors_.first.empty()) return Internal("embree: building the scene: " + errors_.first);
    return Status::Ok();
  }

  // True when the open segment from `origin` to `target` crosses no triangle.
  bool Unobstructed(const glm::dvec3& origin, const glm::dvec3& target) const {
    const glm::dvec3 dir = target - origin;
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRay ray{};
    ray.org_x = static_cast<float>(origin.x);
    ray.org_y = static_cast<float>(origin.y);
    ray.org_z = static_cast<float>(origin.z);
    ray.dir_x = static_cast<float>(dir.x);
    ray.dir_y = static_cast<float>(dir.y);
    ray.dir_z = static_cast<float>(dir.z);
    ray.tnear = 0.0f;
    // t is in units of the unnormalised direction: 1 is the bone. Stop just short of it so a
    // bone point lying on the surface (a joint at a fingertip) still counts as seen.
    ray.tfar = 0.999f;
    ray.mask = 0xffffffffu;
    ray.time = 0.0f;
    rtcOccluded1(scene_, &context, &ray);
    return ray.tfar >= 0.0f;  // Embree sets tfar to -inf on a hit
  }

  const std::string& error() const { return errors_.first; }

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  EmbreeErrors errors_;
};

}  // namespace

double DistanceToSegment(const glm::dvec3& p, const glm::dvec3& a, const glm::dvec3& b,
                         glm::dvec3* closest) {
  const glm::dvec3 ab = b - a;
  const double len2 = glm::dot(ab, ab);
  const double t = len2 > 0.0 ? std::clamp(glm::dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  const glm::dvec3 q = a + t * ab;
  if (closest != nullptr) *closest = q;
  return glm::length(p - q);
}

StatusOr<NearestBones> FindNearestVisibleBones(const TriangleMesh& mesh,
                                               std::span<const BoneSegment> segments,
                                               const BoneVisibilityOptions& options,
                                               const std::function<void(double)>& progress) {
  const std::size_t n = mesh.vertex_count();
  NearestBones out;
  out.joint_begin.assign(n + 1, 0);
  out.distance_m.assign(n, std::numeric_limits<double>::infinity());
  out.joints.reserve(n);

  const bool cast_rays = options.visibility && mesh.triangle_count() > 0 && !segments.empty();
  SurfaceScene scene;
  std::vector<glm::vec3> normals;
  double inset_m = 0.0;
  if (cast_rays) {
    HANDCAST_RETURN_IF_ERROR(scene.Build(mesh));
    normals.resize(n);
    ComputeVertexNormals(mesh.positions_m, mesh.indices, normals);
    // The divergence theorem gives the enclosed volume; it is negative when the triangles wind
    // clockwise seen from outside, and then the normals point in.
    double volume6 = 0.0;
    for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
      const glm::dvec3 a(mesh.positions_m[mesh.indices[3 * t]]);
      const glm::dvec3 b(mesh.positions_m[mesh.indices[3 * t + 1]]);
      const glm::dvec3 c(mesh.positions_m[mesh.indices[3 * t + 2]]);
      volume6 += glm::dot(a, glm::cross(b, c));
    }
    glm::dvec3 lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
    for (const glm::vec3& p : mesh.positions_m) {
      lo = glm::min(lo, glm::dvec3(p));
      hi = glm::max(hi, glm::dvec3(p));
    }
    inset_m = options.inset_fraction * glm::length(hi - lo);
    if (volume6 < 0.0) inset_m = -inset_m;
  }

  // Per vertex: segments by distance, nearest first; the first visible one decides, and the
  // ones within the tie tolerance of it join it.
  std::vector<std::pair<double, std::size_t>> order(segments.size());
  std::vector<glm::dvec3> closest(segments.size());
  const std::size_t report_every = std::max<std::size_t>(1, n / 50);
  for (std::size_t v = 0; v < n; ++v) {
    const glm::dvec3 p(mesh.positions_m[v]);
    for (std::size_t s = 0; s < segments.size(); ++s)
      order[s] = {DistanceToSegment(p, glm::dvec3(segments[s].from_m), glm::dvec3(segments[s].to_m),
                                    &closest[s]),
                  s};
    std::sort(order.begin(), order.end());
    const glm::dvec3 origin = cast_rays ? p - inset_m * glm::dvec3(normals[v]) : p;
    double nearest = std::numeric_limits<double>::infinity();
    const std::size_t first_joint = out.joints.size();
    for (const auto& [distance, s] : order) {
      if (distance > nearest * (1.0 + options.tie_tolerance)) break;
      const int joint = segments[s].joint;
      const auto begin = out.joints.begin() + static_cast<std::ptrdiff_t>(first_joint);
      if (std::find(begin, out.joints.end(), joint) != out.joints.end()) continue;
      bool visible = true;
      if (cast_rays) {
        visible = scene.Unobstructed(origin, closest[s]);
        ++out.rays_cast;
      }
      if (!visible) continue;
      if (out.joints.size() == first_joint) nearest = distance;
      out.joints.push_back(joint);
    }
    out.distance_m[v] = nearest;
    if (out.joints.size() == first_joint) ++out.vertices_seeing_no_bone;
    out.joint_begin[v + 1] = static_cast<std::uint32_t>(out.joints.size());
    if (progress && (v + 1) % report_every == 0) progress(static_cast<double>(v + 1) / n);
  }
  if (!scene.error().empty()) return Internal("embree: casting rays: " + scene.error());
  if (progress) progress(1.0);
  return out;
}

}  // namespace handcast
