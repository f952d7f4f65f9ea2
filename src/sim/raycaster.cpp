// Embree 3 implementation of sim::RayCaster.
#include <sweepmap/core/error.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

namespace sweepmap::sim {
namespace {

void embree_error(void* /*user*/, RTCError code, const char* message) {
  // Errors are checked after each call through rtcGetDeviceError; this only keeps Embree quiet.
  (void)code;
  (void)message;
}

void check_device(RTCDevice device, const char* what) {
  const RTCError err = rtcGetDeviceError(device);
  if (err != RTC_ERROR_NONE) {
    throw InternalError(std::string("Embree failed during ") + what + " (error code " +
                        std::to_string(static_cast<int>(err)) + ")");
  }
}

/// Closest point on triangle (a, b, c) to p (Ericson, Real-Time Collision Detection §5.1.5).
Vec3f closest_on_triangle(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  const Vec3f ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.f && d2 <= 0.f) return a;
  const Vec3f bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.f && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0.f && d1 >= 0.f && d3 <= 0.f) return a + ab * (d1 / (d1 - d3));
  const Vec3f cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.f && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0.f && d2 >= 0.f && d6 <= 0.f) return a + ac * (d2 / (d2 - d6));
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0.f && (d4 - d3) >= 0.f && (d5 - d6) >= 0.f) {
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  }
  const float denom = 1.f / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

struct PointQueryState {
  const scene::TriangleMesh* mesh;
  ClosestPoint best;
};

bool point_query_callback(RTCPointQueryFunctionArguments* args) {
  auto* state = static_cast<PointQueryState*>(args->userPtr);
  const std::uint32_t tri = args->primID;
  const Vec3f p(args->query->x, args->query->y, args->query->z);
  const auto& m = *state->mesh;
  const Vec3f q = closest_on_triangle(p, m.corner(tri, 0), m.corner(tri, 1), m.corner(tri, 2));
  const float d = (q - p).norm();
  if (d < args->query->radius) {
    args->query->radius = d;  // shrink the search
    state->best = {q, d, tri};
    return true;
  }
  return false;
}

}  // namespace

struct RayCaster::Impl {
  scene::TriangleMesh mesh;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

RayCaster::RayCaster(const scene::TriangleMesh& mesh) : impl_(std::make_unique<Impl>()) {
  impl_->mesh = mesh;
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) {
    throw InternalError("Embree could not create a device (error code " +
                        std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  }
  rtcSetDeviceErrorFunction(impl_->device, embree_error, nullptr);
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);

  if (!mesh.triangles.empty()) {
    RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* verts = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                              RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                              mesh.vertices.size()));
    auto* idx = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                3 * sizeof(unsigned), mesh.triangles.size()));
    check_device(impl_->device, "buffer allocation");
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
      std::memcpy(verts + 3 * i, mesh.vertices[i].data(), 3 * sizeof(float));
    }
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
      for (int k = 0; k < 3; ++k) idx[3 * i + k] = static_cast<unsigned>(mesh.triangles[i][k]);
    }
    rtcSetGeometryPointQueryFunction(geom, point_query_callback);
    rtcCommitGeometry(geom);
    rtcAttachGeometry(impl_->scene, geom);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(impl_->scene);
  check_device(impl_->device, "BVH build");
}

RayCaster::~RayCaster() = default;
RayCaster::RayCaster(RayCaster&&) noexcept = default;
RayCaster& RayCaster::operator=(RayCaster&&) noexcept = default;

const scene::TriangleMesh& RayCaster::mesh() const {
  return impl_->mesh;
}

namespace {
void fill_ray1(RTCRayHit& rh, const Vec3f& o, const Vec3f& d, float tmin, float tmax) {
  rh.ray.org_x = o.x();
  rh.ray.org_y = o.y();
  rh.ray.org_z = o.z();
  rh.ray.dir_x = d.x();
  rh.ray.dir_y = d.y();
  rh.ray.dir_z = d.z();
  rh.ray.tnear = tmin;
  rh.ray.tfar = tmax;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.time = 0.f;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
}
}  // namespace

Hit RayCaster::intersect(const Vec3f& origin, const Vec3f& direction, float tmin,
                         float tmax) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  fill_ray1(rh, origin, direction, tmin, tmax);
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return {};
  return {rh.ray.tfar, rh.hit.primID};
}

Hit RayCaster::intersect1_plain(const Ray& ray) const {
  return intersect(ray.origin, ray.direction, ray.tmin, ray.tmax);
}

bool RayCaster::occluded(const Vec3f& origin, const Vec3f& direction, float tmin,
                         float tmax) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay ray;
  ray.org_x = origin.x();
  ray.org_y = origin.y();
  ray.org_z = origin.z();
  ray.dir_x = direction.x();
  ray.dir_y = direction.y();
  ray.dir_z = direction.z();
  ray.tnear = tmin;
  ray.tfar = tmax;
  ray.mask = 0xFFFFFFFFu;
  ray.time = 0.f;
  ray.flags = 0;
  rtcOccluded1(impl_->scene, &ctx, &ray);
  return ray.tfar < 0.f;  // Embree sets tfar = -inf on occlusion
}

void RayCaster::intersect16(const bool valid[16], const float ox[16], const float oy[16],
                            const float oz[16], const float dx[16], const float dy[16],
                            const float dz[16], float tmax, float out_t[16],
                            std::uint32_t out_tri[16], bool coherent) const {
  alignas(64) int valid_mask[16];
  alignas(64) RTCRayHit16 rh;
  for (int i = 0; i < 16; ++i) {
    valid_mask[i] = valid[i] ? -1 : 0;
    rh.ray.org_x[i] = ox[i];
    rh.ray.org_y[i] = oy[i];
    rh.ray.org_z[i] = oz[i];
    rh.ray.dir_x[i] = dx[i];
    rh.ray.dir_y[i] = dy[i];
    rh.ray.dir_z[i] = dz[i];
    rh.ray.tnear[i] = 0.f;
    rh.ray.tfar[i] = tmax;
    rh.ray.mask[i] = 0xFFFFFFFFu;
    rh.ray.time[i] = 0.f;
    rh.ray.flags[i] = 0;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags =
      coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  rtcIntersect16(valid_mask, impl_->scene, &ctx, &rh);
  for (int i = 0; i < 16; ++i) {
    const bool h = valid[i] && rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
    out_t[i] = h ? rh.ray.tfar[i] : std::numeric_limits<float>::infinity();
    out_tri[i] = h ? rh.hit.primID[i] : kNoHit;
  }
}

namespace {
/// Fills packet lanes from rays[base ..]: lanes past the end are invalid copies of rays[base].
void fill_ray16(RTCRay16& r, int valid_mask[16], std::span<const Ray> rays, std::size_t base) {
  for (int i = 0; i < 16; ++i) {
    const std::size_t k = base + i;
    const bool v = k < rays.size();
    valid_mask[i] = v ? -1 : 0;
    const Ray& ray = v ? rays[k] : rays[base];
    r.org_x[i] = ray.origin.x();
    r.org_y[i] = ray.origin.y();
    r.org_z[i] = ray.origin.z();
    r.dir_x[i] = ray.direction.x();
    r.dir_y[i] = ray.direction.y();
    r.dir_z[i] = ray.direction.z();
    r.tnear[i] = ray.tmin;
    r.tfar[i] = ray.tmax;
    r.mask[i] = 0xFFFFFFFFu;
    r.time[i] = 0.f;
    r.flags[i] = 0;
  }
}
}  // namespace

void RayCaster::intersect(std::span<const Ray> rays, std::span<Hit> hits, bool coherent) const {
  if (hits.size() < rays.size()) throw InternalError("RayCaster::intersect: hits span too small");
  const std::size_t packets = (rays.size() + 15) / 16;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, packets, 64), [&](const auto& range) {
    for (std::size_t pk = range.begin(); pk != range.end(); ++pk) {
      alignas(64) int valid_mask[16];
      alignas(64) RTCRayHit16 rh;
      const std::size_t base = pk * 16;
      fill_ray16(rh.ray, valid_mask, rays, base);
      for (int i = 0; i < 16; ++i) {
        rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
      }
      RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      ctx.flags =
          coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
      rtcIntersect16(valid_mask, impl_->scene, &ctx, &rh);
      for (int i = 0; i < 16 && base + i < rays.size(); ++i) {
        if (rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) {
          hits[base + i] = {};
        } else {
          hits[base + i] = {rh.ray.tfar[i], rh.hit.primID[i]};
        }
      }
    }
  });
}

void RayCaster::occluded(std::span<const Ray> rays, std::span<std::uint8_t> blocked) const {
  if (blocked.size() < rays.size()) {
    throw InternalError("RayCaster::occluded: output span too small");
  }
  const std::size_t packets = (rays.size() + 15) / 16;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, packets, 64), [&](const auto& range) {
    for (std::size_t pk = range.begin(); pk != range.end(); ++pk) {
      alignas(64) int valid_mask[16];
      alignas(64) RTCRay16 ray16;
      const std::size_t base = pk * 16;
      fill_ray16(ray16, valid_mask, rays, base);
      RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      rtcOccluded16(valid_mask, impl_->scene, &ctx, &ray16);
      for (int i = 0; i < 16 && base + i < rays.size(); ++i) {
        blocked[base + i] = ray16.tfar[i] < 0.f ? 1 : 0;
      }
    }
  });
}

ClosestPoint RayCaster::closest_point(const Vec3f& p, float max_distance_m) const {
  PointQueryState state{&impl_->mesh, {}};
  if (impl_->mesh.triangles.empty()) return state.best;
  alignas(16) RTCPointQuery query;
  query.x = p.x();
  query.y = p.y();
  query.z = p.z();
  query.time = 0.f;
  query.radius = max_distance_m;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(impl_->scene, &query, &ctx, nullptr, &state);
  return state.best;
}

}  // namespace sweepmap::sim
