#include "btrf/geometry/depth_registration.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "btrf/error.h"
#include "btrf/geometry/depth.h"

namespace btrf {

void DepthRegistration::validate() const {
  depth_camera.validate();
  colour_camera.validate();
  if (!colour_from_depth.allFinite() || colour_from_depth.norm() > 0.5)
    throw Error("depth registration: the colour-from-depth translation must be finite and at most 0.5 m");
}

cv::Mat registerDepth(const cv::Mat& depth_m, const DepthRegistration& registration) {
  registration.validate();
  const CameraModel& dc = registration.depth_camera;
  const CameraModel& cc = registration.colour_camera;
  if (depth_m.type() != CV_32FC1) throw Error("registerDepth: the depth image must be CV_32FC1 metres");
  if (depth_m.cols != dc.width || depth_m.rows != dc.height)
    throw Error("registerDepth: the depth image is " + std::to_string(depth_m.cols) + "x" +
                std::to_string(depth_m.rows) + " but the depth camera is " + std::to_string(dc.width) + "x" +
                std::to_string(dc.height));
  const float inf = std::numeric_limits<float>::infinity();
  cv::Mat out(cc.height, cc.width, CV_32FC1, cv::Scalar(inf));
  const Eigen::Vector3d& t = registration.colour_from_depth;
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      if (!isValidDepth(row[u])) continue;
      const Eigen::Vector3d p = dc.unproject(u, v, row[u]) + t;
      if (!(p.z() > 1e-3)) continue;
      const Eigen::Vector2d q = cc.project(p);
      const double fu = std::floor(q.x()), fv = std::floor(q.y());
      if (!(fu >= -1.0 && fv >= -1.0 && fu < cc.width && fv < cc.height)) continue;
      const int u0 = static_cast<int>(fu), v0 = static_cast<int>(fv);
      const float z = static_cast<float>(p.z());
      for (int dv = 0; dv < 2; ++dv)
        for (int du = 0; du < 2; ++du) {
          const int x = u0 + du, y = v0 + dv;
          if (x < 0 || y < 0 || x >= cc.width || y >= cc.height) continue;
          float& d = out.at<float>(y, x);
          if (z < d) d = z;
        }
    }
  }
  out.setTo(std::numeric_limits<float>::quiet_NaN(), out == inf);
  return out;
}

Eigen::Matrix4d colourPoseFromDepthPose(const Eigen::Matrix4d& world_from_depth,
                                        const DepthRegistration& registration) {
  Eigen::Matrix4d depth_from_colour = Eigen::Matrix4d::Identity();
  depth_from_colour.topRightCorner<3, 1>() = -registration.colour_from_depth;
  return world_from_depth * depth_from_colour;
}

namespace {

struct EdgePixel {
  float u, v, z, weight;
  int frame;
};

// Normalized correlation of the depth edges' weights with the colour gradient magnitude at their projections.
double alignmentScore(const std::vector<EdgePixel>& edges, const std::vector<cv::Mat>& gradient,
                      const CameraModel& depth_camera, double fx, double tx, double ty) {
  double num = 0.0, gg = 0.0, ww = 0.0;
  for (const EdgePixel& e : edges) {
    const double x = (e.u - depth_camera.cx) * e.z / depth_camera.fx + tx;
    const double y = (e.v - depth_camera.cy) * e.z / depth_camera.fy + ty;
    const double uc = depth_camera.cx + fx * x / e.z, vc = depth_camera.cy + fx * y / e.z;
    const cv::Mat& m = gradient[e.frame];
    if (!(uc >= 0.0 && vc >= 0.0 && uc < m.cols - 1 && vc < m.rows - 1)) continue;
    const int iu = static_cast<int>(uc), iv = static_cast<int>(vc);
    const double a = uc - iu, b = vc - iv;
    const float* r0 = m.ptr<float>(iv);
    const float* r1 = m.ptr<float>(iv + 1);
    const double g = (1 - a) * (1 - b) * r0[iu] + a * (1 - b) * r0[iu + 1] + (1 - a) * b * r1[iu] + a * b * r1[iu + 1];
    num += e.weight * g;
    gg += g * g;
    ww += e.weight * e.weight;
  }
  return gg > 0.0 && ww > 0.0 ? num / std::sqrt(gg * ww) : 0.0;
}

}  // namespace

DepthRegistrationEstimate estimateDepthRegistration(const std::vector<cv::Mat>& colour,
                                                    const std::vector<cv::Mat>& depth_m,
                                                    const CameraModel& depth_camera,
                                                    const DepthRegistrationSearch& search) {
  depth_camera.validate();
  if (colour.size() != depth_m.size() || colour.empty())
    throw Error("estimateDepthRegistration: " + std::to_string(colour.size()) + " colour images and " +
                std::to_string(depth_m.size()) + " depth images");
  const double min_fx = search.min_fx > 0.0 ? search.min_fx : 0.8 * depth_camera.fx;
  const double max_fx = search.max_fx > 0.0 ? search.max_fx : 1.05 * depth_camera.fx;
  if (!(min_fx > 0.0 && max_fx > min_fx && max_fx <= 4.0 * depth_camera.fx && search.max_translation_m >= 0.0 &&
        search.max_translation_m <= 0.2))
    throw Error("estimateDepthRegistration: bad search ranges (focal lengths " + std::to_string(min_fx) + " to " +
                std::to_string(max_fx) + ", translation up to " + std::to_string(search.max_translation_m) + " m)");
  const cv::Size size(depth_camera.width, depth_camera.height);
  std::vector<cv::Mat> gradient;
  std::vector<EdgePixel> edges;
  for (size_t k = 0; k < colour.size(); ++k) {
    if (colour[k].size() != size || depth_m[k].size() != size || depth_m[k].type() != CV_32FC1 ||
        (colour[k].type() != CV_8UC3 && colour[k].type() != CV_8UC1))
      throw Error("estimateDepthRegistration: frame " + std::to_string(k) +
                  " is not 8-bit colour and CV_32FC1 depth of the depth camera's size");
    cv::Mat grey, g, gx, gy, mag;
    if (colour[k].channels() == 3)
      cv::cvtColor(colour[k], grey, cv::COLOR_BGR2GRAY);
    else
      grey = colour[k];
    grey.convertTo(g, CV_32F);
    cv::GaussianBlur(g, g, cv::Size(5, 5), 1.5);
    cv::Sobel(g, gx, CV_32F, 1, 0);
    cv::Sobel(g, gy, CV_32F, 0, 1);
    cv::magnitude(gx, gy, mag);
    gradient.push_back(mag);
    mag = cv::Mat();  // the stored gradient keeps its pixels
    // Depth edges: steps of inverse depth inside the valid area, at the foreground's depth (the nearest in 5x5:
    // the occluding contour is the colour edge).
    cv::Mat valid(size, CV_8U), inverse(size, CV_32F), far(size, CV_32F);
    for (int v = 0; v < size.height; ++v)
      for (int u = 0; u < size.width; ++u) {
        const float d = depth_m[k].at<float>(v, u);
        const bool ok = isValidDepth(d);
        valid.at<uchar>(v, u) = ok ? 255 : 0;
        inverse.at<float>(v, u) = ok ? 1.f / d : 0.f;
        far.at<float>(v, u) = ok ? d : 1e6f;
      }
    cv::Mat near, inner;
    cv::erode(far, near, cv::Mat(), cv::Point(-1, -1), 2);
    cv::erode(valid, inner, cv::Mat(), cv::Point(-1, -1), 3);
    cv::Sobel(inverse, gx, CV_32F, 1, 0, 3);
    cv::Sobel(inverse, gy, CV_32F, 0, 1, 3);
    cv::magnitude(gx, gy, mag);
    for (int v = 8; v < size.height - 8; ++v)
      for (int u = 8; u < size.width - 8; ++u) {
        const float w = mag.at<float>(v, u);
        if (!inner.at<uchar>(v, u) || w < search.min_inverse_depth_step) continue;
        edges.push_back({static_cast<float>(u), static_cast<float>(v), near.at<float>(v, u), std::min(w, 2.f),
                         static_cast<int>(k)});
      }
  }
  if (edges.size() < 1000)
    throw Error("estimateDepthRegistration: " + std::to_string(edges.size()) +
                " depth-edge pixels in all the frames, fewer than 1000: use frames with more depth edges");
  // At most 200 000 edge pixels, evenly spread.
  if (edges.size() > 200000) {
    const size_t step = (edges.size() + 199999) / 200000;
    std::vector<EdgePixel> kept;
    for (size_t i = 0; i < edges.size(); i += step) kept.push_back(edges[i]);
    edges.swap(kept);
  }
  DepthRegistrationEstimate best;
  best.frames = static_cast<int>(colour.size());
  best.edge_pixels = static_cast<long>(edges.size());
  best.score = -1.0;
  auto consider = [&](double fx, double tx, double ty) {
    const double s = alignmentScore(edges, gradient, depth_camera, fx, tx, ty);
    if (s > best.score) {
      best.score = s;
      best.fx = fx;
      best.colour_from_depth = Eigen::Vector3d(tx, ty, 0.0);
    }
  };
  // A coarse grid (1/60 of the depth focal length, 10 px at 585; 1 cm), then three rounds of 1 px and 1 mm steps
  // around the best.
  const double tm = search.max_translation_m, coarse = depth_camera.fx / 60.0;
  for (double fx = min_fx; fx <= max_fx + 1e-9; fx += coarse)
    for (double tx = -tm; tx <= tm + 1e-9; tx += 0.01)
      for (double ty = -tm; ty <= tm + 1e-9; ty += 0.01) consider(fx, tx, ty);
  for (int round = 0; round < 3; ++round) {
    const double f0 = best.fx;
    for (double fx = std::max(min_fx, f0 - coarse); fx <= std::min(max_fx, f0 + coarse) + 1e-9; fx += 1.0)
      consider(fx, best.colour_from_depth.x(), best.colour_from_depth.y());
    const double x0 = best.colour_from_depth.x();
    for (double tx = x0 - 0.01; tx <= x0 + 0.01 + 1e-9; tx += 0.001) consider(best.fx, tx, best.colour_from_depth.y());
    const double y0 = best.colour_from_depth.y();
    for (double ty = y0 - 0.01; ty <= y0 + 0.01 + 1e-9; ty += 0.001) consider(best.fx, best.colour_from_depth.x(), ty);
  }
  best.score_same_pixel = alignmentScore(edges, gradient, depth_camera, depth_camera.fx, 0.0, 0.0);
  return best;
}

}  // namespace btrf
