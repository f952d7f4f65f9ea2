#pragma once
/// \file
/// Image files (through OpenCV inside src/), written atomically.

#include <sweepmap/sim/camera.hpp>

#include <cstdint>
#include <filesystem>
#include <vector>

namespace sweepmap::io {

/// 32-bit float TIFF of the depth along the optical axis in metres (+inf where nothing was hit).
void write_depth_tiff(const std::filesystem::path& path, const sim::DepthFrame& frame);
/// 8-bit grey PNG, row-major `width × height`.
void write_gray_png(const std::filesystem::path& path, int width, int height,
                    const std::vector<std::uint8_t>& pixels);
/// RGB PNG of the normals, (n + 1) / 2 per channel (x → red, y → green, z → blue); black = none.
void write_normals_png(const std::filesystem::path& path, const sim::DepthFrame& frame);
/// 8-bit RGB PNG, row-major, 3 bytes per pixel in R, G, B order.
void write_rgb_png(const std::filesystem::path& path, int width, int height,
                   const std::vector<std::uint8_t>& rgb);
/// Reads a float TIFF written by write_depth_tiff (for tests and tools).
std::vector<float> read_depth_tiff(const std::filesystem::path& path, int& width, int& height);

}  // namespace sweepmap::io
