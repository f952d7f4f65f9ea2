#include <sweepmap/core/error.hpp>
#include <sweepmap/recon/prior_depth.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <random>

namespace sweepmap::recon {

PriorDepth parse_prior_depth(const std::string& text) {
  if (text == "gt") return PriorDepth::GroundTruth;
  if (text == "completed") return PriorDepth::Completed;
  throw InputError("--prior-depth '" + text + "': expected gt or completed");
}

EdgeFill parse_edge_fill(const std::string& text) {
  if (text == "foreground") return EdgeFill::Foreground;
  if (text == "nearest") return EdgeFill::Nearest;
  if (text == "free") return EdgeFill::Free;
  throw InputError("edge fill (--edge-fill, recon.edge_fill) '" + text +
                   "': expected foreground, free or nearest");
}

std::vector<std::uint8_t> textured_image(const sim::DepthFrame& frame) {
  std::vector<std::uint8_t> img(frame.intrinsics.pixels(), 0);
  const Vec3f sun = Vec3f(0.45f, -0.45f, 0.77f).normalized();
  const bool have_normals = frame.normal.size() == img.size();
  for (int v = 0; v < frame.height(); ++v) {
    for (int u = 0; u < frame.width(); ++u) {
      const std::size_t i = frame.index(u, v);
      if (!std::isfinite(frame.depth_m[i])) continue;
      // Tri-planar checker: the two world axes most across the surface (a wall at x = const
      // must not flicker between cells).
      const Vec3d p = frame.point(u, v) + Vec3d(0.31, 0.53, 0.71);
      int skip = 2;
      if (have_normals) frame.normal[i].cwiseAbs().maxCoeff(&skip);
      long cell = 0;
      for (int k = 0; k < 3; ++k) {
        if (k != skip) cell += static_cast<long>(std::floor(p[k] / 2.0));
      }
      const float albedo = (cell & 1) ? 0.9f : 0.45f;
      const float lambert = have_normals ? std::max(0.f, frame.normal[i].dot(sun)) : 0.8f;
      img[i] = static_cast<std::uint8_t>(
          std::clamp((0.25f + 0.75f * lambert) * albedo * 255.f, 1.f, 255.f));
    }
  }
  return img;
}

std::vector<SparsePoint> sparse_depth(const sim::DepthFrame& frame,
                                      const std::vector<std::uint8_t>& image,
                                      const SparseDepthParams& params, std::uint64_t frame_seed) {
  // Shi–Tomasi corners bucketed over an 8 × 6 grid, as SLAM front ends spread their features:
  // goodFeaturesToTrack per cell (through a mask would rescan the image), so the corner
  // response is computed once and each cell takes its best local maxima.
  const cv::Mat gray(frame.height(), frame.width(), CV_8UC1,
                     const_cast<std::uint8_t*>(image.data()));
  cv::Mat eig;
  cv::cornerMinEigenVal(gray, eig, 3, 3);
  double best = 0.0;
  cv::minMaxLoc(eig, nullptr, &best);
  cv::Mat dilated;
  cv::dilate(eig, dilated, cv::Mat());
  constexpr int kCellsX = 8, kCellsY = 6;
  const int per_cell = std::max(1, params.max_points / (kCellsX * kCellsY));
  const double min_d2 = params.min_distance_px * params.min_distance_px;
  std::vector<cv::Point2f> corners;
  for (int cy = 0; cy < kCellsY; ++cy) {
    for (int cx = 0; cx < kCellsX; ++cx) {
      const int u0 = cx * frame.width() / kCellsX, u1 = (cx + 1) * frame.width() / kCellsX;
      const int v0 = cy * frame.height() / kCellsY, v1 = (cy + 1) * frame.height() / kCellsY;
      std::vector<std::pair<float, cv::Point2f>> cand;
      for (int v = std::max(v0, 1); v < std::min(v1, frame.height() - 1); ++v) {
        for (int u = std::max(u0, 1); u < std::min(u1, frame.width() - 1); ++u) {
          const float e = eig.at<float>(v, u);
          if (e > params.quality * best && e >= dilated.at<float>(v, u)) {
            cand.push_back({e, cv::Point2f(static_cast<float>(u), static_cast<float>(v))});
          }
        }
      }
      std::sort(cand.begin(), cand.end(), [](const auto& a, const auto& b) {
        return a.first > b.first ||
               (a.first == b.first &&
                (a.second.y < b.second.y || (a.second.y == b.second.y && a.second.x < b.second.x)));
      });
      int taken = 0;
      const std::size_t first = corners.size();
      for (const auto& [e, pt] : cand) {
        if (taken >= per_cell) break;
        bool far = true;
        for (std::size_t k = first; k < corners.size() && far; ++k) {
          const cv::Point2f d = corners[k] - pt;
          far = d.x * d.x + d.y * d.y >= min_d2;
        }
        if (!far) continue;
        corners.push_back(pt);
        ++taken;
      }
    }
  }
  std::mt19937_64 rng(params.seed * 0x9E3779B97F4A7C15ull + frame_seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<SparsePoint> out;
  out.reserve(corners.size());
  for (const auto& c : corners) {
    const int u = std::clamp(static_cast<int>(c.x), 0, frame.width() - 1);
    const int v = std::clamp(static_cast<int>(c.y), 0, frame.height() - 1);
    const float z = frame.depth_m[frame.index(u, v)];
    if (!std::isfinite(z) || z <= 0.f) continue;
    const Vec3d ray = sim::pixel_ray_camera(frame.intrinsics, u, v);
    const double range = z * ray.norm();
    const double noisy = z + gauss(rng) * params.noise_per_m2 * range * range;
    if (noisy <= 0.1) continue;
    out.push_back(
        {static_cast<float>(u) + 0.5f, static_cast<float>(v) + 0.5f, static_cast<float>(noisy)});
  }
  return out;
}

sim::DepthFrame complete_depth(const sim::DepthFrame& frame, const std::vector<std::uint8_t>& image,
                               const std::vector<SparsePoint>& points,
                               const SparseDepthParams& params) {
  sim::DepthFrame out;
  out.intrinsics = frame.intrinsics;
  out.pose = frame.pose;
  const float inf = std::numeric_limits<float>::infinity();
  out.depth_m.assign(frame.intrinsics.pixels(), inf);
  out.triangle.assign(frame.intrinsics.pixels(), sim::kNoHit);
  if (points.size() < 3) return out;
  const int w = frame.width(), h = frame.height();

  // Nearest fill everywhere first (a distance transform's label map gives the nearest point).
  cv::Mat seeds(h, w, CV_8UC1, cv::Scalar(255));
  cv::Mat index_of(h, w, CV_32SC1, cv::Scalar(-1));
  for (std::size_t i = 0; i < points.size(); ++i) {
    const int u = static_cast<int>(points[i].u), v = static_cast<int>(points[i].v);
    seeds.at<std::uint8_t>(v, u) = 0;
    index_of.at<int>(v, u) = static_cast<int>(i);
  }
  cv::Mat dist, labels;
  cv::distanceTransform(seeds, dist, labels, cv::DIST_L2, cv::DIST_MASK_PRECISE,
                        cv::DIST_LABEL_PIXEL);
  // Labels number the zero pixels in scan order; map label → point.
  std::vector<int> label_point(points.size() + 2, -1);
  for (int v = 0, k = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      if (seeds.at<std::uint8_t>(v, u) == 0) label_point[++k] = index_of.at<int>(v, u);
    }
  }
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const int lbl = labels.at<int>(v, u);
      if (lbl > 0 && lbl < static_cast<int>(label_point.size()) && label_point[lbl] >= 0) {
        out.depth_m[static_cast<std::size_t>(v) * w + u] = points[label_point[lbl]].depth_m;
      }
    }
  }

  // Inside the Delaunay triangles of the points, interpolate inverse depth (affine in the image
  // for a plane), except across discontinuities where the nearest fill stays.
  cv::Subdiv2D subdiv(cv::Rect(0, 0, w, h));
  for (const auto& p : points) subdiv.insert(cv::Point2f(p.u, p.v));
  std::vector<cv::Vec6f> tris;
  subdiv.getTriangleList(tris);
  auto find = [&](float x, float y) -> int {
    const int u = static_cast<int>(x), v = static_cast<int>(y);
    if (u < 0 || v < 0 || u >= w || v >= h) return -1;
    return index_of.at<int>(v, u);
  };
  for (const auto& t : tris) {
    const int ia = find(t[0], t[1]), ib = find(t[2], t[3]), ic = find(t[4], t[5]);
    if (ia < 0 || ib < 0 || ic < 0) continue;  // a virtual outer vertex
    const SparsePoint &a = points[ia], &b = points[ib], &c = points[ic];
    const float ia_z = 1.f / a.depth_m, ib_z = 1.f / b.depth_m, ic_z = 1.f / c.depth_m;
    const float lo = std::min({ia_z, ib_z, ic_z}), hi = std::max({ia_z, ib_z, ic_z});
    // Across a discontinuity: the nearest fill stays, or the foreground (the greatest inverse
    // depth) fills the triangle.
    const bool edge = (hi - lo) / hi > params.discontinuity;
    if (edge && params.edge_fill == EdgeFill::Nearest) continue;
    const float det = (b.v - c.v) * (a.u - c.u) + (c.u - b.u) * (a.v - c.v);
    if (std::abs(det) < 1e-6f) continue;
    const int u0 = std::max(0, static_cast<int>(std::floor(std::min({a.u, b.u, c.u}))));
    const int u1 = std::min(w - 1, static_cast<int>(std::ceil(std::max({a.u, b.u, c.u}))));
    const int v0 = std::max(0, static_cast<int>(std::floor(std::min({a.v, b.v, c.v}))));
    const int v1 = std::min(h - 1, static_cast<int>(std::ceil(std::max({a.v, b.v, c.v}))));
    for (int v = v0; v <= v1; ++v) {
      for (int u = u0; u <= u1; ++u) {
        const float x = u + 0.5f, y = v + 0.5f;
        const float l0 = ((b.v - c.v) * (x - c.u) + (c.u - b.u) * (y - c.v)) / det;
        const float l1 = ((c.v - a.v) * (x - c.u) + (a.u - c.u) * (y - c.v)) / det;
        const float l2 = 1.f - l0 - l1;
        if (l0 < -1e-4f || l1 < -1e-4f || l2 < -1e-4f) continue;
        out.depth_m[static_cast<std::size_t>(v) * w + u] =
            !edge ? 1.f / (l0 * ia_z + l1 * ib_z + l2 * ic_z)
                  : (params.edge_fill == EdgeFill::Free ? -1.f / hi : 1.f / hi);
      }
    }
  }
  // The sky stays empty: the camera sees that nothing is there.
  for (std::size_t i = 0; i < out.depth_m.size(); ++i) {
    if (image[i] == 0) out.depth_m[i] = inf;
    // Free-only pixels (negative) saw no surface.
    out.triangle[i] = std::isfinite(out.depth_m[i]) && out.depth_m[i] > 0.f ? 0u : sim::kNoHit;
  }
  return out;
}

sim::DepthFrame prior_depth(const sim::DepthFrame& rendered, PriorDepth mode,
                            const SparseDepthParams& params, std::uint64_t frame_seed) {
  if (mode == PriorDepth::GroundTruth) {
    sim::DepthFrame out;
    out.intrinsics = rendered.intrinsics;
    out.pose = rendered.pose;
    out.depth_m = rendered.depth_m;
    out.triangle = rendered.triangle;
    return out;
  }
  const auto image = textured_image(rendered);
  const auto points = sparse_depth(rendered, image, params, frame_seed);
  return complete_depth(rendered, image, points, params);
}

}  // namespace sweepmap::recon
