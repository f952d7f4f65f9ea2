#include <sweepmap/core/error.hpp>
#include <sweepmap/eval/line_plot.hpp>
#include <sweepmap/io/atomic_file.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace sweepmap::eval {

void LinePlot::save(const std::filesystem::path& path) const {
  cv::Mat img(height_px, width_px, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 20, top = 35, bottom = 50;
  const int pw = width_px - left - right, ph = height_px - top - bottom;
  double x0 = 1e300, x1 = -1e300, y0 = 0.0, y1 = -1e300;
  for (const auto& s : series) {
    for (double v : s.x) x0 = std::min(x0, v), x1 = std::max(x1, v);
    for (double v : s.y) y0 = std::min(y0, v), y1 = std::max(y1, v);
  }
  if (!(x1 > x0)) x0 = 0.0, x1 = 1.0;
  if (!(y1 > y0)) y1 = y0 + 1.0;
  y1 += 0.05 * (y1 - y0);
  auto px = [&](double x, double y) {
    return cv::Point(left + static_cast<int>(std::lround((x - x0) / (x1 - x0) * pw)),
                     top + ph - static_cast<int>(std::lround((y - y0) / (y1 - y0) * ph)));
  };
  const cv::Scalar ink(40, 40, 40), grid(225, 225, 225);
  char buf[64];
  for (int i = 0; i <= 5; ++i) {
    const double y = y0 + (y1 - y0) * i / 5.0, x = x0 + (x1 - x0) * i / 5.0;
    cv::line(img, px(x0, y), px(x1, y), grid, 1);
    cv::line(img, px(x, y0), px(x, y1), grid, 1);
    std::snprintf(buf, sizeof buf, "%.3g", y);
    cv::putText(img, buf, px(x0, y) + cv::Point(-60, 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1,
                cv::LINE_AA);
    std::snprintf(buf, sizeof buf, "%.4g", x);
    cv::putText(img, buf, px(x, y0) + cv::Point(-15, 18), cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1,
                cv::LINE_AA);
  }
  cv::rectangle(img, px(x0, y1), px(x1, y0), ink, 1);
  cv::putText(img, title, cv::Point(left, 22), cv::FONT_HERSHEY_SIMPLEX, 0.55, ink, 1, cv::LINE_AA);
  cv::putText(img, x_label, cv::Point(left + pw / 2 - 40, height_px - 12), cv::FONT_HERSHEY_SIMPLEX,
              0.45, ink, 1, cv::LINE_AA);
  cv::putText(img, y_label, cv::Point(4, top - 8), cv::FONT_HERSHEY_SIMPLEX, 0.45, ink, 1,
              cv::LINE_AA);
  int legend_y = top + 16;
  for (const auto& s : series) {
    const cv::Scalar c(s.color[2], s.color[1], s.color[0]);
    std::vector<cv::Point> pts;
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      pts.push_back(px(s.x[i], s.y[i]));
    }
    if (pts.size() >= 2) cv::polylines(img, pts, false, c, 2, cv::LINE_AA);
    if (pts.size() == 1) cv::circle(img, pts[0], 4, c, cv::FILLED);
    cv::line(img, cv::Point(left + pw - 150, legend_y - 4),
             cv::Point(left + pw - 125, legend_y - 4), c, 2);
    cv::putText(img, s.name, cv::Point(left + pw - 120, legend_y), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                ink, 1, cv::LINE_AA);
    legend_y += 16;
  }
  io::write_atomically(path, [&](const std::filesystem::path& tmp) {
    if (!cv::imwrite(tmp.string(), img)) {
      throw InputError("output '" + path.string() + "': OpenCV could not write the image");
    }
  });
}

}  // namespace sweepmap::eval
