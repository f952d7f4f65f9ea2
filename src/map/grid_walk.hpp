#pragma once
// Private helpers of the map module: grid traversal along a segment, index order.
#include <sweepmap/core/types.hpp>

#include <cmath>
#include <cstdlib>
#include <limits>

namespace sweepmap::map::detail {

/// Calls f(cell) for every cell of a regular grid (cell side `cell`, cell i covers
/// [i·cell, (i+1)·cell)) crossed by the segment a → b, in order (Amanatides & Woo traversal).
template <typename F>
void walk_cells(const Vec3d& a, const Vec3d& b, double cell, F&& f) {
  const Vec3d pa = a / cell, pb = b / cell;
  Vec3i c(static_cast<int>(std::floor(pa.x())), static_cast<int>(std::floor(pa.y())),
          static_cast<int>(std::floor(pa.z())));
  const Vec3i end(static_cast<int>(std::floor(pb.x())), static_cast<int>(std::floor(pb.y())),
                  static_cast<int>(std::floor(pb.z())));
  const Vec3d d = pb - pa;
  constexpr double inf = std::numeric_limits<double>::infinity();
  int step[3];
  double t_max[3], t_delta[3];
  for (int i = 0; i < 3; ++i) {
    if (d[i] > 0.0) {
      step[i] = 1;
      t_max[i] = (c[i] + 1.0 - pa[i]) / d[i];
      t_delta[i] = 1.0 / d[i];
    } else if (d[i] < 0.0) {
      step[i] = -1;
      t_max[i] = (pa[i] - c[i]) / -d[i];
      t_delta[i] = -1.0 / d[i];
    } else {
      step[i] = 0;
      t_max[i] = inf;
      t_delta[i] = inf;
    }
  }
  f(c);
  int guard = std::abs(end.x() - c.x()) + std::abs(end.y() - c.y()) + std::abs(end.z() - c.z());
  while (guard-- > 0) {
    int axis = t_max[0] < t_max[1] ? 0 : 1;
    if (t_max[2] < t_max[axis]) axis = 2;
    if (t_max[axis] > 1.0) break;
    c[axis] += step[axis];
    t_max[axis] += t_delta[axis];
    f(c);
  }
}

inline bool index_less(const Vec3i& a, const Vec3i& b) {
  if (a.x() != b.x()) return a.x() < b.x();
  if (a.y() != b.y()) return a.y() < b.y();
  return a.z() < b.z();
}

}  // namespace sweepmap::map::detail
