#include "btrf/rgb/keypoint_matching.h"

#include <cmath>

#include "btrf/error.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

void KeypointMapOptions::validate() const {
  keyframes.validate();
  sift.validate();
  if (!(max_depth_step > 0.0) || !std::isfinite(max_depth_step))
    throw Error("keypoint map max_depth_step must be positive");
}

KeypointMap buildKeypointMap(const std::vector<RgbdFrame>& frames, const KeypointMapOptions& options,
                             const std::function<void(size_t, size_t)>& progress) {
  options.validate();
  KeypointMap map;
  KeyframeSelector keyframes(options.keyframes);
  for (size_t f = 0; f < frames.size(); ++f) {
    const RgbdFrame& frame = frames[f];
    if (progress) progress(f, frames.size());
    if (!frame.has_pose || frame.depth.empty() || !frame.world_from_camera.allFinite()) continue;
    frame.validate();  // 8-bit BGR colour, CV_32FC1 depth of its size: else a btrf::Error naming what is wrong
    if (!keyframes.accept(frame.world_from_camera)) continue;
    const SiftKeypoints kp = detectRootSift(frame.color, options.sift);
    const Eigen::Matrix3d r = frame.world_from_camera.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = frame.world_from_camera.topRightCorner<3, 1>();
    for (size_t i = 0; i < kp.pixels.size(); ++i) {
      Eigen::Vector3d p;
      if (!keypointCameraPoint(kp.pixels[i], frame.depth, frame.camera, frame.camera, options.max_depth_step, &p))
        continue;
      map.positions.push_back((r * p + t).cast<float>());
      const float* d = kp.root_sift.ptr<float>(static_cast<int>(i));
      for (int k = 0; k < kKeypointDescriptorSize; ++k)
        map.descriptors.push_back(
            static_cast<uint8_t>(std::lround(std::min(1.f, std::max(0.f, d[k])) * kKeypointDescriptorScale)));
    }
  }
  if (progress) progress(frames.size(), frames.size());
  return map;
}

KeypointMatcher::KeypointMatcher(std::shared_ptr<const KeypointMap> map) : map_(std::move(map)) {
  if (!map_ || map_->empty()) throw Error("keypoint matcher: the keypoint map is empty");
  map_->validate();
  cv::Mat(static_cast<int>(map_->size()), kKeypointDescriptorSize, CV_8U,
          const_cast<uint8_t*>(map_->descriptors.data()))
      .convertTo(descriptors_, CV_32F, 1.0 / kKeypointDescriptorScale);
  built_ = std::async(std::launch::async, [this] {
             // The randomized kd-trees draw from this thread's cv::theRNG(): a fixed seed for the build, so that the
             // same model gives the same matches in every process.
             cv::theRNG() = cv::RNG(0x6b657970u);
             index_ = std::make_unique<cv::flann::Index>(descriptors_, cv::flann::KDTreeIndexParams(4),
                                                         cvflann::FLANN_DIST_L2);
           }).share();
}

KeypointMatcher::~KeypointMatcher() {
  if (built_.valid()) built_.wait();
}

std::vector<KeypointMatch> KeypointMatcher::match(const cv::Mat& root_sift, float ratio, double distinct_m,
                                                  int neighbours) const {
  std::vector<KeypointMatch> out;
  if (root_sift.empty() || map_->size() < 2) return out;  // a ratio test needs a second point
  if (root_sift.type() != CV_32F || root_sift.cols != kKeypointDescriptorSize)
    throw Error("keypoint matcher: the query descriptors must be N x 128 CV_32F");
  const int k = std::max(2, std::min<int>(neighbours, static_cast<int>(map_->size())));
  built_.get();  // the kd-tree (waits while it is being built)
  cv::Mat indices, distances;  // FLANN's L2 distances are squared
  {
    std::lock_guard<std::mutex> lock(mutex_);
    index_->knnSearch(root_sift, indices, distances, k, cv::flann::SearchParams(64));
  }
  const float ratio2 = ratio * ratio;
  const float distinct2 = static_cast<float>(distinct_m * distinct_m);
  for (int q = 0; q < root_sift.rows; ++q) {
    const int best = indices.at<int>(q, 0);
    if (best < 0 || best >= static_cast<int>(map_->size())) continue;
    for (int j = 1; j < k; ++j) {
      const int other = indices.at<int>(q, j);
      if (other < 0 || other >= static_cast<int>(map_->size())) break;
      if ((map_->positions[other] - map_->positions[best]).squaredNorm() <= distinct2) continue;
      if (distances.at<float>(q, 0) < ratio2 * distances.at<float>(q, j)) out.push_back({q, best});
      break;
    }
  }
  return out;
}

}  // namespace btrf
