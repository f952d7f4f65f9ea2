#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>
#include <sweepmap/io/image.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace sweepmap::io {
namespace fs = std::filesystem;
namespace {

void imwrite_atomically(const fs::path& path, const cv::Mat& image) {
  write_atomically(path, [&](const fs::path& tmp) {
    if (!cv::imwrite(tmp.string(), image)) {
      throw InputError("output '" + path.string() + "': OpenCV could not write the image");
    }
  });
}

}  // namespace

void write_depth_tiff(const fs::path& path, const sim::DepthFrame& frame) {
  cv::Mat image(frame.height(), frame.width(), CV_32FC1, const_cast<float*>(frame.depth_m.data()));
  imwrite_atomically(path, image);
}

void write_gray_png(const fs::path& path, int width, int height,
                    const std::vector<std::uint8_t>& pixels) {
  if (pixels.size() != static_cast<std::size_t>(width) * height) {
    throw InternalError("write_gray_png: pixel count does not match the size");
  }
  cv::Mat image(height, width, CV_8UC1, const_cast<std::uint8_t*>(pixels.data()));
  imwrite_atomically(path, image);
}

void write_rgb_png(const fs::path& path, int width, int height,
                   const std::vector<std::uint8_t>& rgb) {
  if (rgb.size() != static_cast<std::size_t>(width) * height * 3) {
    throw InternalError("write_rgb_png: pixel count does not match the size");
  }
  cv::Mat image(height, width, CV_8UC3);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const std::size_t i = (static_cast<std::size_t>(v) * width + u) * 3;
      image.at<cv::Vec3b>(v, u) = cv::Vec3b(rgb[i + 2], rgb[i + 1], rgb[i]);  // OpenCV is BGR
    }
  }
  imwrite_atomically(path, image);
}

void write_normals_png(const fs::path& path, const sim::DepthFrame& frame) {
  std::vector<std::uint8_t> rgb(frame.intrinsics.pixels() * 3, 0);
  if (frame.normal.size() == frame.intrinsics.pixels()) {
    for (std::size_t i = 0; i < frame.normal.size(); ++i) {
      if (frame.triangle[i] == sim::kNoHit) continue;
      for (int k = 0; k < 3; ++k) {
        rgb[3 * i + k] = static_cast<std::uint8_t>(
            std::clamp((frame.normal[i][k] + 1.f) * 0.5f * 255.f + 0.5f, 0.f, 255.f));
      }
    }
  }
  write_rgb_png(path, frame.width(), frame.height(), rgb);
}

std::vector<float> read_depth_tiff(const fs::path& path, int& width, int& height) {
  const cv::Mat image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (image.empty() || image.type() != CV_32FC1) {
    throw InputError("depth image '" + path.string() + "': not a 32-bit float TIFF");
  }
  width = image.cols;
  height = image.rows;
  std::vector<float> out(static_cast<std::size_t>(width) * height);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u)
      out[static_cast<std::size_t>(v) * width + u] = image.at<float>(v, u);
  }
  return out;
}

}  // namespace sweepmap::io
