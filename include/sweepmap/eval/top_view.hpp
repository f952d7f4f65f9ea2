#pragma once
/// \file
/// Top-down pictures for people: the scene as a shaded height map (orthographic, one vertical
/// ray per pixel) with paths, points and markers drawn over it in colours. eval may read the
/// ground truth; the plot is for reports, never an input to planning.

#include <sweepmap/io/ply.hpp>
#include <sweepmap/sim/raycaster.hpp>

#include <filesystem>
#include <memory>
#include <vector>

namespace sweepmap::eval {

/// Distinct colours for drones / clusters (index modulo the palette).
io::Rgb palette(std::size_t i);

class TopView {
 public:
  /// Renders `world` over the x/y box [min_xy, max_xy] (mesh-local frame) at most `max_px`
  /// pixels on the longer side.
  TopView(const sim::RayCaster& world, const Vec2d& min_xy, const Vec2d& max_xy, int max_px = 1000);
  ~TopView();
  TopView(const TopView&) = delete;
  TopView& operator=(const TopView&) = delete;

  void polyline(const std::vector<Vec3d>& points, io::Rgb color, int thickness_px = 2);
  void point(const Vec3d& p, io::Rgb color, int radius_px = 3);
  void marker(const Vec3d& p, io::Rgb color, int size_px = 10);  ///< a cross, e.g. the depot
  void label(const Vec3d& p, const std::string& text, io::Rgb color);
  /// Writes the PNG atomically.
  void save(const std::filesystem::path& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sweepmap::eval
