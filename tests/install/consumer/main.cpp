// A user's program: builds a procedural scene, casts one ray at it through the installed library.
#include <sweepmap/scene/procedural.hpp>
#include <sweepmap/sim/raycaster.hpp>
#include <sweepmap/version.hpp>

#include <cmath>
#include <cstdio>

int main() {
  const auto mesh = sweepmap::scene::make_tower({});
  const sweepmap::sim::RayCaster caster(mesh);
  const auto hit = caster.intersect({0.0, 0.0, 500.0}, {0.0, 0.0, -1.0});
  std::printf("sweepmap %s: %zu triangles, hit at %.2f m\n", sweepmap::kVersion,
              mesh.num_triangles(), hit.distance_m);
  return hit.hit() && std::isfinite(hit.distance_m) ? 0 : 1;
}
