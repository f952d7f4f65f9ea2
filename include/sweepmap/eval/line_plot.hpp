#pragma once
/// \file
/// A small line plot (x/y series with axes, ticks and a legend) written as PNG, for reports:
/// speed over time per drone, coverage over mission time.

#include <sweepmap/io/ply.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace sweepmap::eval {

struct Series {
  std::string name;
  std::vector<double> x, y;
  io::Rgb color{0, 0, 0};
};

struct LinePlot {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  int width_px = 900, height_px = 420;
  /// Writes the PNG atomically.
  void save(const std::filesystem::path& path) const;
};

}  // namespace sweepmap::eval
