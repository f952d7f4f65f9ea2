// Procedural test scenes built from boxes and quads.
#include <sweepmap/scene/clean.hpp>
#include <sweepmap/scene/procedural.hpp>

#include <random>

namespace sweepmap::scene {
namespace {

void add_triangle(TriangleMesh& mesh, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const int base = static_cast<int>(mesh.vertices.size());
  mesh.vertices.push_back(a.cast<float>());
  mesh.vertices.push_back(b.cast<float>());
  mesh.vertices.push_back(c.cast<float>());
  mesh.triangles.emplace_back(base, base + 1, base + 2);
  mesh.face_normals.push_back((b - a).cross(c - a).normalized().cast<float>());
}

void add_quad(TriangleMesh& mesh, const Vec3d& a, const Vec3d& b, const Vec3d& c, const Vec3d& d) {
  add_triangle(mesh, a, b, c);
  add_triangle(mesh, a, c, d);
}

}  // namespace

void add_box(TriangleMesh& mesh, const Vec3d& lo, const Vec3d& hi) {
  const Vec3d p000(lo.x(), lo.y(), lo.z()), p100(hi.x(), lo.y(), lo.z());
  const Vec3d p010(lo.x(), hi.y(), lo.z()), p110(hi.x(), hi.y(), lo.z());
  const Vec3d p001(lo.x(), lo.y(), hi.z()), p101(hi.x(), lo.y(), hi.z());
  const Vec3d p011(lo.x(), hi.y(), hi.z()), p111(hi.x(), hi.y(), hi.z());
  add_quad(mesh, p000, p010, p110, p100);  // bottom (-Z)
  add_quad(mesh, p001, p101, p111, p011);  // top (+Z)
  add_quad(mesh, p000, p100, p101, p001);  // -Y
  add_quad(mesh, p010, p011, p111, p110);  // +Y
  add_quad(mesh, p000, p001, p011, p010);  // -X
  add_quad(mesh, p100, p110, p111, p101);  // +X
}

void add_ground(TriangleMesh& mesh, const Vec3d& lo, const Vec3d& hi, double z) {
  add_quad(mesh, {lo.x(), lo.y(), z}, {hi.x(), lo.y(), z}, {hi.x(), hi.y(), z},
           {lo.x(), hi.y(), z});
}

TriangleMesh make_bunker(const BunkerParams& p) {
  TriangleMesh m;
  const double g = 0.5 * p.ground_m;
  add_ground(m, {-g, -g, 0}, {g, g, 0});
  // Main block, centred at x = -4, under a roof slab that overhangs on every side.
  const Vec3d c(-4.0, 0.0, 0.0);
  const Vec3d half(0.5 * p.block_x_m, 0.5 * p.block_y_m, 0.0);
  add_box(m, c - half, c + half + Vec3d(0, 0, p.block_z_m));
  const Vec3d roof_half = half + Vec3d(p.roof_overhang_m, p.roof_overhang_m, 0.0);
  add_box(m, c - roof_half + Vec3d(0, 0, p.block_z_m),
          c + roof_half + Vec3d(0, 0, p.block_z_m + p.roof_thickness_m));
  // Raised block on four pillars beside it: the open underside.
  const double s = p.raised_size_m, x0 = c.x() + roof_half.x() + 2.0, y0 = -0.5 * s;
  const double pw = 0.6;
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      const double px = x0 + i * (s - pw), py = y0 + j * (s - pw);
      add_box(m, {px, py, 0.0}, {px + pw, py + pw, p.raised_clearance_m});
    }
  }
  add_box(m, {x0, y0, p.raised_clearance_m},
          {x0 + s, y0 + s, p.raised_clearance_m + p.raised_height_m});
  clean_mesh(m);
  return m;
}

std::vector<Aabb> box_city_boxes(const CityParams& p) {
  std::vector<Aabb> boxes;
  std::mt19937_64 rng(p.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double pitch = p.lot_m + p.street_m;
  const double w = p.cols * pitch - p.street_m, h = p.rows * pitch - p.street_m;
  const Vec3d origin(-0.5 * w, -0.5 * h, 0.0);
  auto box = [&](const Vec3d& lo, const Vec3d& hi) {
    Aabb b;
    b.min = lo;
    b.max = hi;
    boxes.push_back(b);
  };
  for (int r = 0; r < p.rows; ++r) {
    for (int c = 0; c < p.cols; ++c) {
      const double height = p.min_height_m + unit(rng) * (p.max_height_m - p.min_height_m);
      const double kind = unit(rng);
      const Vec3d lo = origin + Vec3d(c * pitch, r * pitch, 0.0);
      const Vec3d hi = lo + Vec3d(p.lot_m, p.lot_m, height);
      if (kind < p.arcade_fraction) {
        // Arcade: upper floors on corner pillars over a recessed ground floor.
        const double floor = 3.5, pw = 0.8, recess = 2.5;
        for (int i = 0; i < 2; ++i) {
          for (int j = 0; j < 2; ++j) {
            const Vec3d pl = lo + Vec3d(i * (p.lot_m - pw), j * (p.lot_m - pw), 0.0);
            box(pl, pl + Vec3d(pw, pw, floor));
          }
        }
        box(lo + Vec3d(recess, recess, 0.0), Vec3d(hi.x() - recess, hi.y() - recess, floor));
        box(Vec3d(lo.x(), lo.y(), floor), hi);
      } else if (kind < p.arcade_fraction + p.overhang_fraction) {
        // Cantilevered slab half-way up one side.
        box(lo, hi);
        const double z = 0.5 * height, depth = 3.0;
        box(Vec3d(lo.x(), lo.y() - depth, z), Vec3d(hi.x(), lo.y(), z + 0.6));
      } else {
        box(lo, hi);
      }
    }
  }
  return boxes;
}

TriangleMesh make_box_city(const CityParams& p) {
  TriangleMesh m;
  const double pitch = p.lot_m + p.street_m;
  const double w = p.cols * pitch - p.street_m, h = p.rows * pitch - p.street_m;
  const Vec3d origin(-0.5 * w, -0.5 * h, 0.0);
  add_ground(m, origin - Vec3d(p.margin_m, p.margin_m, 0),
             origin + Vec3d(w + p.margin_m, h + p.margin_m, 0));
  for (const Aabb& b : box_city_boxes(p)) add_box(m, b.min, b.max);
  clean_mesh(m);
  return m;
}

TriangleMesh make_bridge(const BridgeParams& p) {
  TriangleMesh m;
  const double hl = 0.5 * p.length_m, hw = 0.5 * p.width_m;
  add_ground(m, {-hl - 5.0, -0.5 * p.ground_width_m, 0}, {hl + 5.0, 0.5 * p.ground_width_m, 0});
  add_box(m, {-hl, -hw, p.clearance_m}, {hl, hw, p.clearance_m + p.deck_thickness_m});
  for (int i = 0; i < p.pillars; ++i) {
    const double x = p.pillars == 1 ? 0.0 : -hl + 2.0 + i * (p.length_m - 4.0) / (p.pillars - 1);
    const double hp = 0.5 * p.pillar_m;
    add_box(m, {x - hp, -hp, 0.0}, {x + hp, hp, p.clearance_m});
  }
  clean_mesh(m);
  return m;
}

TriangleMesh make_tower(const TowerParams& p) {
  TriangleMesh m;
  const double g = 0.5 * p.ground_m, s = 0.5 * p.shaft_m, t = 0.5 * p.tank_m;
  add_ground(m, {-g, -g, 0}, {g, g, 0});
  add_box(m, {-s, -s, 0.0}, {s, s, p.height_m});
  add_box(m, {-t, -t, p.height_m}, {t, t, p.height_m + p.tank_height_m});
  clean_mesh(m);
  return m;
}

}  // namespace sweepmap::scene
