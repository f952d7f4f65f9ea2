#include <sweepmap/core/error.hpp>
#include <sweepmap/eval/top_view.hpp>
#include <sweepmap/io/atomic_file.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sweepmap::eval {

io::Rgb palette(std::size_t i) {
  static const io::Rgb colors[] = {{230, 25, 75},   {60, 180, 75},  {0, 130, 200},  {245, 130, 48},
                                   {145, 30, 180},  {70, 240, 240}, {240, 50, 230}, {210, 245, 60},
                                   {250, 190, 212}, {0, 128, 128},  {170, 110, 40}, {128, 0, 0}};
  return colors[i % (sizeof(colors) / sizeof(colors[0]))];
}

struct TopView::Impl {
  cv::Mat image;
  Vec2d min_xy;
  double px_per_m = 1.0;
  cv::Point to_px(const Vec3d& p) const {
    return cv::Point(
        static_cast<int>(std::lround((p.x() - min_xy.x()) * px_per_m)),
        static_cast<int>(std::lround(image.rows - 1 - (p.y() - min_xy.y()) * px_per_m)));
  }
};

namespace {
cv::Scalar bgr(io::Rgb c) {
  return cv::Scalar(c[2], c[1], c[0]);
}
}  // namespace

TopView::TopView(const sim::RayCaster& world, const Vec2d& min_xy, const Vec2d& max_xy, int max_px)
    : impl_(std::make_unique<Impl>()) {
  const Vec2d ext = (max_xy - min_xy).cwiseMax(Vec2d(1e-3, 1e-3));
  impl_->min_xy = min_xy;
  impl_->px_per_m = max_px / ext.maxCoeff();
  const int w = std::max(1, static_cast<int>(std::ceil(ext.x() * impl_->px_per_m)));
  const int h = std::max(1, static_cast<int>(std::ceil(ext.y() * impl_->px_per_m)));
  impl_->image = cv::Mat(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  const Aabb box = world.mesh().bounds();
  if (box.empty()) return;
  const float top = static_cast<float>(box.max.z() + 1.0), zmin = static_cast<float>(box.min.z());
  const float zspan = std::max(1e-3f, top - 1.f - zmin);
  std::vector<sim::Ray> rays(static_cast<std::size_t>(w) * h);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      sim::Ray& r = rays[static_cast<std::size_t>(v) * w + u];
      r.origin = Vec3f(static_cast<float>(min_xy.x() + (u + 0.5) / impl_->px_per_m),
                       static_cast<float>(min_xy.y() + (h - v - 0.5) / impl_->px_per_m), top);
      r.direction = Vec3f(0, 0, -1);
    }
  }
  std::vector<sim::Hit> hits(rays.size());
  world.intersect(rays, hits, true);
  const Vec3f sun = Vec3f(0.45f, -0.45f, 0.77f).normalized();
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const sim::Hit& hit = hits[static_cast<std::size_t>(v) * w + u];
      if (!hit.hit()) continue;
      Vec3f n = world.mesh().face_normals[hit.triangle];
      if (n.z() < 0) n = -n;
      const float z = top - hit.distance_m;
      const float height = std::clamp((z - zmin) / zspan, 0.f, 1.f);
      const float shade = 0.55f + 0.35f * std::max(0.f, n.dot(sun)) + 0.1f * height;
      const auto g = static_cast<std::uint8_t>(std::clamp(shade * 235.f, 0.f, 255.f));
      impl_->image.at<cv::Vec3b>(v, u) = cv::Vec3b(g, g, g);
    }
  }
}

TopView::~TopView() = default;

void TopView::polyline(const std::vector<Vec3d>& points, io::Rgb color, int thickness) {
  std::vector<cv::Point> px;
  px.reserve(points.size());
  for (const auto& p : points) px.push_back(impl_->to_px(p));
  if (px.size() >= 2) {
    cv::polylines(impl_->image, px, false, bgr(color), thickness, cv::LINE_AA);
  }
}

void TopView::point(const Vec3d& p, io::Rgb color, int radius) {
  cv::circle(impl_->image, impl_->to_px(p), radius, bgr(color), cv::FILLED, cv::LINE_AA);
}

void TopView::marker(const Vec3d& p, io::Rgb color, int size) {
  cv::drawMarker(impl_->image, impl_->to_px(p), bgr(color), cv::MARKER_TILTED_CROSS, size, 2);
}

void TopView::label(const Vec3d& p, const std::string& text, io::Rgb color) {
  cv::putText(impl_->image, text, impl_->to_px(p) + cv::Point(6, -6), cv::FONT_HERSHEY_SIMPLEX,
              0.45, bgr(color), 1, cv::LINE_AA);
}

void TopView::save(const std::filesystem::path& path) const {
  io::write_atomically(path, [&](const std::filesystem::path& tmp) {
    if (!cv::imwrite(tmp.string(), impl_->image)) {
      throw InputError("output '" + path.string() + "': OpenCV could not write the image");
    }
  });
}

}  // namespace sweepmap::eval
