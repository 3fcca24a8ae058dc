#include "btrf/rgb/rgb_sfm.h"

#include <cmath>
#include <cstdint>
#include <unordered_map>

#include <opencv2/imgcodecs.hpp>

#include "btrf/error.h"
#include "btrf/rgb/label_triangulation.h"

namespace btrf {

RgbSampleSet rgbSamplesFromSfm(const cv::Mat& color, const SfmModel& model, const SfmImage& image,
                               const RgbTrainingOptions& options, double max_distance_px) {
  if (!(max_distance_px >= 1e-3)) throw Error("max_distance_px must be at least 0.001");
  const SfmCamera& cam = model.camera(image);
  if (color.cols != cam.pinhole.width || color.rows != cam.pinhole.height)
    throw Error("SfM image " + image.name + " is " + std::to_string(color.cols) + "x" + std::to_string(color.rows) +
                ", its camera " + std::to_string(cam.pinhole.width) + "x" + std::to_string(cam.pinhole.height));
  const std::vector<SfmObservation> obs = projectObservations(model, image);
  // A grid of cells of max_distance_px: the nearest projection is in the keypoint's cell or a neighbour.
  // Only projections in the image or near it take part (one far outside, or not finite, matches no keypoint),
  // so the cell indices are small: unsigned keys, no overflow.
  const double cell = max_distance_px;
  const auto near = [&](double u, double v, double margin) {  // false for NaN
    return u >= -margin && v >= -margin && u < cam.pinhole.width + margin && v < cam.pinhole.height + margin;
  };
  auto key = [&](double u, double v) {
    const auto cu = static_cast<uint64_t>(static_cast<int64_t>(std::floor(u / cell)) + (int64_t{1} << 20));
    const auto cv = static_cast<uint64_t>(static_cast<int64_t>(std::floor(v / cell)) + (int64_t{1} << 20));
    return (cu << 32) | cv;
  };
  std::unordered_multimap<uint64_t, size_t> grid;
  for (size_t k = 0; k < obs.size(); ++k)
    if (near(obs[k].pixel.x(), obs[k].pixel.y(), 2 * cell)) grid.emplace(key(obs[k].pixel.x(), obs[k].pixel.y()), k);
  const SiftKeypoints kp = detectRootSift(color, options.sift);
  RgbSampleSet out;
  out.frames = 1;
  out.keypoints = static_cast<int64_t>(kp.pixels.size());
  out.root_sift.create(static_cast<int>(kp.pixels.size()), kSiftSize, CV_32F);
  int kept = 0;
  for (size_t i = 0; i < kp.pixels.size(); ++i) {
    const Eigen::Vector2d u = cam.undistort(kp.pixels[i].cast<double>());
    if (!near(u.x(), u.y(), 3 * cell)) continue;  // nothing within max_distance_px in the grid
    double best = max_distance_px * max_distance_px;
    long which = -1;
    for (int du = -1; du <= 1; ++du)
      for (int dv = -1; dv <= 1; ++dv) {
        const auto range = grid.equal_range(key(u.x() + du * cell, u.y() + dv * cell));
        for (auto it = range.first; it != range.second; ++it) {
          const double d = (obs[it->second].pixel - u).squaredNorm();
          if (d <= best) {
            best = d;
            which = static_cast<long>(it->second);
          }
        }
      }
    if (which < 0) continue;
    out.world.push_back(obs[which].world.cast<float>());
    out.pixels.push_back(kp.pixels[i]);
    kp.root_sift.row(static_cast<int>(i)).copyTo(out.root_sift.row(kept));
    ++kept;
  }
  out.root_sift = out.root_sift.rowRange(0, kept).clone();
  return out;
}

RgbSampleSet rgbSamplesFromSfmModel(const SfmModel& model, const std::string& image_dir,
                                    const RgbTrainingOptions& options, CameraModel* camera, double max_distance_px) {
  if (model.images.empty()) throw Error("the SfM model has no image");
  std::vector<RgbSampleSet> per_image(model.images.size());
  std::vector<std::string> errors(model.images.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (long i = 0; i < static_cast<long>(model.images.size()); ++i) {
    const SfmImage& im = model.images[i];
    try {
      const std::string path = image_dir + "/" + im.name;
      const cv::Mat color = cv::imread(path, cv::IMREAD_COLOR);
      if (color.empty()) throw Error("cannot read SfM image " + path);
      per_image[i] = rgbSamplesFromSfm(color, model, im, options, max_distance_px);
    } catch (const std::exception& e) {
      errors[i] = e.what();
    }
  }
  for (const std::string& e : errors)
    if (!e.empty()) throw Error(e);
  RgbSampleSet all;
  for (const RgbSampleSet& s : per_image) all.append(s);
  if (camera) *camera = model.camera(model.images.front()).pinhole;
  return all;
}

RgbSampleSet rgbSamplesFromDataset(const Dataset& dataset, const CameraModel& depth_camera,
                                   const RgbTrainingOptions& options, LabelTriangulationStats* triangulation) {
  std::vector<size_t> usable;
  for (size_t i = 0; i < dataset.frames.size(); ++i)
    if (dataset.frames[i].has_pose) usable.push_back(i);
  if (usable.empty()) throw Error(dataset.root + ": no frame with a ground-truth pose to train on");
  std::vector<RgbSampleSet> per_frame(usable.size());
  std::vector<Eigen::Matrix4d> poses(usable.size(), Eigen::Matrix4d::Identity());
  std::vector<std::string> errors(usable.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (long k = 0; k < static_cast<long>(usable.size()); ++k) {
    try {
      const RgbdFrame frame = dataset.load(usable[k]);
      if (frame.depth.empty()) throw Error(frame.name + ": RGB training from RGB-D frames needs depth");
      per_frame[k] =
          rgbSamplesFromRgbd(frame.color, frame.depth, frame.camera, depth_camera, frame.world_from_camera, options);
      poses[k] = frame.world_from_camera;
    } catch (const std::exception& e) {
      errors[k] = e.what();
    }
  }
  for (const std::string& e : errors)
    if (!e.empty()) throw Error(e);
  const LabelTriangulationStats t = triangulateLabels(&per_frame, poses, dataset.camera, options.triangulation);
  if (triangulation) *triangulation = t;
  RgbSampleSet samples;
  for (const RgbSampleSet& s : per_frame) samples.append(s);
  return samples;
}

RgbSampleSet rgbSamplesFromFrames(const std::vector<RgbdFrame>& frames, const RgbTrainingOptions& options,
                                  LabelTriangulationStats* triangulation) {
  if (frames.empty()) throw Error("no frame with a pose to train the SIFT forest on");
  std::vector<RgbSampleSet> per_frame(frames.size());
  std::vector<Eigen::Matrix4d> poses(frames.size(), Eigen::Matrix4d::Identity());
  std::vector<std::string> errors(frames.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (long k = 0; k < static_cast<long>(frames.size()); ++k) {
    const RgbdFrame& frame = frames[k];
    try {
      if (frame.depth.empty()) throw Error(frame.name + ": RGB training from RGB-D frames needs depth");
      per_frame[k] = rgbSamplesFromRgbd(frame.color, frame.depth, frame.camera, frame.camera, frame.world_from_camera,
                                        options);
      poses[k] = frame.world_from_camera;
    } catch (const std::exception& e) {
      errors[k] = e.what();
    }
  }
  for (const std::string& e : errors)
    if (!e.empty()) throw Error(e);
  const LabelTriangulationStats t = triangulateLabels(&per_frame, poses, frames.front().camera, options.triangulation);
  if (triangulation) *triangulation = t;
  RgbSampleSet samples;
  for (const RgbSampleSet& s : per_frame) samples.append(s);
  return samples;
}

}  // namespace btrf
