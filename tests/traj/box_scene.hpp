#pragma once
// A test scene given as boxes over a ground plane, seen two ways: as the planner's exact
// distance field and as the ground-truth triangle mesh the validation audits against.
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/traj/analytic_field.hpp>

#include <memory>
#include <vector>

namespace sweepmap::traj::testing {

struct BoxScene {
  BoxField field;
  scene::TriangleMesh mesh;
  std::unique_ptr<sim::RayCaster> caster;

  BoxScene(const std::vector<Aabb>& boxes, double ground_half_m = 80.0) {
    field.boxes = boxes;
    field.ground_z_m = 0.0;
    scene::add_ground(mesh, {-ground_half_m, -ground_half_m, 0}, {ground_half_m, ground_half_m, 0});
    for (const Aabb& b : boxes) scene::add_box(mesh, b.min, b.max);
    caster = std::make_unique<sim::RayCaster>(mesh);
  }
};

inline Aabb box(const Vec3d& lo, const Vec3d& hi) {
  Aabb b;
  b.min = lo;
  b.max = hi;
  return b;
}

}  // namespace sweepmap::traj::testing

namespace sweepmap::traj::testing {

/// A voxel-grid version of another field, interpolated trilinearly like an ESDF: distances are
/// truncated at `horizon_m`, the gradient is the interpolant's, space outside the grid unknown.
class VoxelField : public map::DistanceField {
 public:
  VoxelField(const map::DistanceField& exact, const Aabb& region, double voxel_m, double horizon_m)
      : lo_(region.min), voxel_(voxel_m), horizon_(horizon_m) {
    n_ = ((region.max - region.min) / voxel_m).array().ceil().cast<int>() + 1;
    d_.resize(static_cast<std::size_t>(n_.x()) * n_.y() * n_.z());
    for (int z = 0; z < n_.z(); ++z)
      for (int y = 0; y < n_.y(); ++y)
        for (int x = 0; x < n_.x(); ++x)
          d_[index(x, y, z)] =
              std::min(horizon_m, exact.query(lo_ + voxel_m * Vec3d(x, y, z))->distance_m);
  }
  std::optional<map::DistanceSample> query(const Vec3d& p) const override {
    const Vec3d g = (p - lo_) / voxel_;
    const Eigen::Vector3i i0 = g.array().floor().cast<int>();
    if ((i0.array() < 0).any() || (i0.array() + 1 >= n_.array()).any()) return std::nullopt;
    const Vec3d f = g - i0.cast<double>();
    double c[2][2][2];
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b)
        for (int e = 0; e < 2; ++e) c[a][b][e] = d_[index(i0.x() + a, i0.y() + b, i0.z() + e)];
    auto lerp = [](double u, double v, double t) { return u + t * (v - u); };
    map::DistanceSample s;
    const double x00 = lerp(c[0][0][0], c[1][0][0], f.x()),
                 x10 = lerp(c[0][1][0], c[1][1][0], f.x());
    const double x01 = lerp(c[0][0][1], c[1][0][1], f.x()),
                 x11 = lerp(c[0][1][1], c[1][1][1], f.x());
    const double y0 = lerp(x00, x10, f.y()), y1 = lerp(x01, x11, f.y());
    s.distance_m = lerp(y0, y1, f.z());
    // Gradient of the trilinear interpolant.
    Vec3d grad;
    grad.z() = (y1 - y0) / voxel_;
    grad.y() = lerp(x10 - x00, x11 - x01, f.z()) / voxel_;
    const double dx00 = c[1][0][0] - c[0][0][0], dx10 = c[1][1][0] - c[0][1][0];
    const double dx01 = c[1][0][1] - c[0][0][1], dx11 = c[1][1][1] - c[0][1][1];
    grad.x() = lerp(lerp(dx00, dx10, f.y()), lerp(dx01, dx11, f.y()), f.z()) / voxel_;
    s.gradient = grad.norm() > 1e-9 ? Vec3d(grad.normalized()) : Vec3d::Zero();
    return s;
  }
  double max_distance_m() const override { return horizon_; }

 private:
  std::size_t index(int x, int y, int z) const {
    return (static_cast<std::size_t>(z) * n_.y() + y) * n_.x() + x;
  }
  Vec3d lo_;
  double voxel_, horizon_;
  Eigen::Vector3i n_;
  std::vector<double> d_;
};

}  // namespace sweepmap::traj::testing
