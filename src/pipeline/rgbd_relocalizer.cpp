#include "btrf/pipeline/rgbd_relocalizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <sstream>

#include "btrf/error.h"
#include "btrf/geometry/depth.h"
#include "btrf/map/map_refinement.h"
#include "btrf/ransac/within_prior.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "btrf/rgb/sift_features.h"

namespace btrf {
namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// A keypoint whose 3x3 depth neighbourhood varies more than this (relative) has no depth (keypointCameraPoint), as
// when the keypoint map was built.
const double kKeypointDepthStep = KeypointMapOptions{}.max_depth_step;

// The keypoint stage's covariance is the rigid fit's, calibrated as the forest's, times this. The stage runs on the
// views the forest cannot place, and there its poses carry a bias of a degree or two that the fit's residuals do
// not show: on the far cross-validation fold (F, every held-out frame through the stage) the median 6-dof NEES
// was 37.6 against the 5.35 of a calibrated covariance (interleaved folds: 2.8 and 10.0). 7 makes fold F's median
// about calibrated; nearer views get a conservative covariance (docs/results.md, "Keypoints matched to the
// training keyframes").
constexpr double kKeypointCovarianceScale = 7.0;

// Up to n distinct pixels with valid depth, uniformly at random (deterministic for the seed).
std::vector<PixelSample> samplePixels(const cv::Mat& depth, int n, uint64_t seed) {
  std::vector<PixelSample> out;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> du(0, depth.cols - 1), dv(0, depth.rows - 1);
  std::vector<uint8_t> taken(static_cast<size_t>(depth.rows) * depth.cols, 0);
  const long attempts = 20L * n;
  for (long a = 0; a < attempts && static_cast<int>(out.size()) < n; ++a) {
    const int u = du(rng), v = dv(rng);
    const float d = depth.at<float>(v, u);
    uint8_t& t = taken[static_cast<size_t>(v) * depth.cols + u];
    if (t || !isValidDepth(d)) continue;
    t = 1;
    out.push_back({static_cast<uint16_t>(u), static_cast<uint16_t>(v), d});
  }
  return out;
}

}  // namespace

void KeypointStageOptions::validate() const {
  if (enabled != 0 && enabled != 1) throw Error("keypoint_stage must be 0 or 1");
  if (!(below_inlier_ratio >= 0.0 && below_inlier_ratio <= 1.01))
    throw Error("keypoint_below_inlier_ratio must be in [0, 1.01]");
  if (!(ratio > 0.f && ratio <= 1.f)) throw Error("keypoint_ratio must be in (0, 1]");
  if (!(distinct_m >= 0.0) || !std::isfinite(distinct_m)) throw Error("keypoint distinct_m must be >= 0");
  if (!(inlier_threshold_m > 0.0) || !std::isfinite(inlier_threshold_m))
    throw Error("keypoint_inlier_threshold_m must be positive");
  if (min_inliers < 3) throw Error("keypoint_min_inliers must be >= 3");
  if (hypotheses < 1) throw Error("keypoint hypotheses must be >= 1");
}

void RgbdRelocalizerOptions::validate() const {
  if (num_pixels < 3) throw Error("num_pixels must be >= 3");
  prediction.validate();
  sift_prediction.validate();
  if (sift_weight < 1 || sift_weight > 100) throw Error("sift_weight must be in [1, 100]");
  if (sift_candidate < 0 || sift_candidate > 2) throw Error("sift_candidate must be 0, 1 or 2");
  keypoints.validate();
  map_refinement.validate();
  verifier.validate();
  ransac.validate();
  kabsch.validate();
  if (min_inliers < 3) throw Error("min_inliers must be >= 3");
  for (double t : refine_thresholds_m)
    if (!(t > 0.0) || !std::isfinite(t)) throw Error("refine_thresholds_m must be positive");
  if (!(refine_below_inlier_ratio >= 0.0) || !std::isfinite(refine_below_inlier_ratio))
    throw Error("refine_below_inlier_ratio must be >= 0");
  if (!(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0)) throw Error("min_inlier_ratio must be in [0, 1]");
  if (!(min_inlier_ratio_cv_factor >= 0.0 && min_inlier_ratio_cv_factor <= 1.0))
    throw Error("min_inlier_ratio_cv_factor must be in [0, 1]");
  if (threads < 0) throw Error("threads must be >= 0");
}

Eigen::Matrix<double, 6, 6> rigidPoseCovariance(const Pose& world_from_camera, const Eigen::Matrix3Xd& camera_points,
                                                const Eigen::Matrix3Xd& world_points) {
  Eigen::Matrix<double, 6, 6> jtj = Eigen::Matrix<double, 6, 6>::Zero();
  double sq = 0.0;
  const Eigen::Index n = camera_points.cols();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = world_from_camera * camera_points.col(i).eval();
    Eigen::Matrix<double, 3, 6> j;
    j << Eigen::Matrix3d::Identity(), -skew(p);  // d(p + dt + dtheta x p) / d(dt, dtheta)
    jtj += j.transpose() * j;
    sq += (p - world_points.col(i)).squaredNorm();
  }
  const double dof = std::max<double>(1.0, 3.0 * n - 6.0);
  const double sigma2 = sq / dof;
  Eigen::Matrix<double, 6, 6> cov = sigma2 * jtj.completeOrthogonalDecomposition().pseudoInverse();
  return 0.5 * (cov + cov.transpose());
}

RgbdRelocalizer::RgbdRelocalizer(std::shared_ptr<const Forest> forest, const RgbdRelocalizerOptions& options,
                                 std::shared_ptr<const RgbForest> sift,
                                 std::shared_ptr<const KeypointMatcher> keypoints,
                                 std::shared_ptr<const MapRefiner> map)
    : ForestRelocalizer(std::move(forest), options),
      sift_(std::move(sift)),
      keypoints_(std::move(keypoints)),
      map_(std::move(map)) {
  if (sift_ && sift_->numTrees() == 0) throw Error("the SIFT forest of an RGB-D model has no trees");
  if (sift_) {
    RgbRelocalizerOptions rgb;
    rgb.prediction = options_.sift_prediction;
    rgb.threads = options_.threads;
    sift_stage_ = std::make_shared<const RgbRelocalizer>(sift_, rgb);
  }
  if (!keypoints_ && forest_->hasKeypointMap())
    keypoints_ = std::make_shared<const KeypointMatcher>(forest_->keypointMap());
}

std::string RgbdRelocalizer::describe() const {
  const CameraModel& c = forest_->camera();
  std::ostringstream s;
  s << "RGB-D model: " << forest_->numTrees() << " trees, trained with fx " << c.fx << " at " << c.width << "x"
    << c.height;
  if (keypoints_) s << ", with a keypoint map of " << keypoints_->map().size() << " points";
  if (map_) s << ", with a map of " << map_->size() << " points to refine against";
  if (sift_) s << ", with a SIFT forest of " << sift_->numTrees() << " trees (" << sift_->dims() << "-d)";
  if (const auto& g = forest_->depthRegistration())
    s << ", on depth registered to colour by btrf_train (depth camera fx " << g->depth_camera.fx
      << ", colour-from-depth " << g->colour_from_depth.x() << "," << g->colour_from_depth.y() << ","
      << g->colour_from_depth.z() << " m)";
  return s.str();
}

namespace {

// The query of one frame: sampled pixels with depth, their camera points and the forest's predictions
// (numTrees() per pixel).
struct Query {
  std::vector<PixelSample> pixels;
  std::vector<Eigen::Vector3f> camera_points, world_points;
};

// Validates the frame and samples its pixels; false with r->failure_reason when it cannot give a pose.
bool sampleQuery(const RgbdFrame& frame, const RgbdRelocalizerOptions& options, Query* q, RelocalizationResult* r) {
  try {
    frame.validate();
  } catch (const Error& e) {
    r->failure_reason = e.what();
    return false;
  }
  if (frame.depth.empty()) {
    r->failure_reason = "the frame has no depth image (the RGB-D forest needs depth)";
    return false;
  }
  const auto t0 = std::chrono::steady_clock::now();
  q->pixels = samplePixels(frame.depth, options.num_pixels, options.seed);
  if (q->pixels.size() < 3) {
    r->failure_reason = "too few pixels with valid depth (" + std::to_string(q->pixels.size()) + ")";
    return false;
  }
  if (q->pixels.size() < static_cast<size_t>(options.min_inliers)) {
    r->failure_reason = std::to_string(q->pixels.size()) + " pixels with valid depth cannot give min_inliers " +
                        std::to_string(options.min_inliers);
    return false;
  }
  q->camera_points.resize(q->pixels.size());
  for (size_t i = 0; i < q->pixels.size(); ++i)
    q->camera_points[i] = frame.camera.unproject(q->pixels[i].u, q->pixels[i].v, q->pixels[i].depth).cast<float>();
  r->correspondences = static_cast<int>(q->pixels.size());
  r->timings.prepare_ms = msSince(t0);
  return true;
}

// A forest with empty leaves (LeafAdapter) may predict nothing for some trees of a pixel: those slots repeat the
// pixel's first prediction (the nearest-prediction residual of the Kabsch estimator is unchanged), and pixels
// without any prediction are dropped. False with r->failure_reason when too few pixels are left.
bool keepPredictedPixels(int per_pixel, int min_inliers, Query* q, std::vector<TreePrediction>* predictions,
                         RelocalizationResult* r) {
  size_t kept = 0;
  for (size_t i = 0; i < q->pixels.size(); ++i) {
    const TreePrediction* first = nullptr;
    for (int t = 0; t < per_pixel && !first; ++t)
      if ((*predictions)[i * per_pixel + t].valid()) first = &(*predictions)[i * per_pixel + t];
    if (!first) continue;
    const TreePrediction fill = *first;
    for (int t = 0; t < per_pixel; ++t) {
      const TreePrediction& p = (*predictions)[i * per_pixel + t];
      (*predictions)[kept * per_pixel + t] = p.valid() ? p : fill;
    }
    q->pixels[kept] = q->pixels[i];
    q->camera_points[kept] = q->camera_points[i];
    ++kept;
  }
  q->pixels.resize(kept);
  q->camera_points.resize(kept);
  predictions->resize(kept * per_pixel);
  r->correspondences = static_cast<int>(kept);
  if (kept < 3 || kept < static_cast<size_t>(min_inliers)) {
    r->failure_reason = "too few pixels reach a leaf with samples (" + std::to_string(kept) + ")";
    return false;
  }
  return true;
}

// A camera's intrinsics scaled to an image's size (the SIFT forest's colour camera on the frame's colour image).
CameraModel scaledTo(CameraModel camera, const cv::Mat& image) {
  const double sx = static_cast<double>(image.cols) / camera.width;
  const double sy = static_cast<double>(image.rows) / camera.height;
  camera.fx *= sx, camera.cx *= sx, camera.fy *= sy, camera.cy *= sy;
  camera.width = image.cols, camera.height = image.rows;
  return camera;
}

// The SIFT forest's correspondences, appended to the query as pixels of their own: each keypoint with a smooth
// depth (keypointCameraPoint through the SIFT forest's colour camera, scaled to the frame's size: as its labels
// were made) and a prediction within the descriptor distance. per_pixel predictions each: the nearest by
// descriptor distance, the nearest repeated where fewer trees predicted (the Kabsch residual takes the nearest).
void addSiftCorrespondences(const RgbdFrame& frame, const RgbForest& sift, int per_pixel,
                            const RgbdRelocalizerOptions& options, Query* q, RelocalizationResult* r) {
  const CameraModel camera = scaledTo(sift.camera(), frame.color);
  const auto t0 = std::chrono::steady_clock::now();
  SiftKeypoints kp;
  std::vector<float> descriptors;
  std::vector<RgbPrediction> predictions;
  RgbPredictionOptions prediction = options.sift_prediction;
  prediction.threads = options.threads;
  double descriptor_ms = 0.0;
  auto t1 = t0;
  try {  // as the RGB-only pipeline's: OpenCV may throw on an odd image; the frame then runs on the forest alone
    kp = detectRootSift(frame.color, sift.trainingOptions().sift);
    descriptors = sift.projection().projectAll(kp.root_sift);
    descriptor_ms = msSince(t0);
    t1 = std::chrono::steady_clock::now();
    sift.predict(descriptors, prediction, &predictions);
  } catch (const std::exception&) {
    return;
  }
  r->timings.descriptor_ms += descriptor_ms;
  const size_t trees = sift.numTrees();
  std::vector<const RgbPrediction*> near;
  for (size_t i = 0; i < kp.pixels.size(); ++i) {
    near.clear();
    for (size_t t = 0; t < trees; ++t) {
      const RgbPrediction& p = predictions[i * trees + t];
      if (p.distance <= prediction.max_descriptor_distance) near.push_back(&p);
    }
    if (near.empty()) continue;
    Eigen::Vector3d p_camera;
    if (!keypointCameraPoint(kp.pixels[i], frame.depth, camera, camera, sift.trainingOptions().max_depth_step,
                             &p_camera))
      continue;
    std::sort(near.begin(), near.end(),
              [](const RgbPrediction* a, const RgbPrediction* b) { return a->distance < b->distance; });
    PixelSample px;
    px.u = static_cast<uint16_t>(std::lround(kp.pixels[i].x()));
    px.v = static_cast<uint16_t>(std::lround(kp.pixels[i].y()));
    px.depth = static_cast<float>(p_camera.z());
    for (int k = 0; k < options.sift_weight; ++k) {  // the same correspondence, sift_weight times
      q->pixels.push_back(px);
      q->camera_points.push_back(p_camera.cast<float>());
      for (int t = 0; t < per_pixel; ++t)
        q->world_points.push_back(near[std::min(static_cast<size_t>(t), near.size() - 1)]->point);
    }
  }
  r->timings.forest_ms += msSince(t1);
  r->correspondences = static_cast<int>(q->pixels.size());
}

// The extra refinement stages (refine_thresholds_m), each kept while it leaves at least min_inliers. They move
// the pose only: *inliers becomes the inliers of the final pose within the main threshold (estimator's), so that
// min_inliers, min_inlier_ratio and the covariance judge the pose as without the stages.
void refineTighter(const Query& q, int per_pixel, const RgbdRelocalizerOptions& options,
                   const PreemptiveRansacOptions& ransac, const KabschEstimator& estimator, Pose* pose,
                   std::vector<size_t>* inliers) {
  if (options.refine_thresholds_m.empty()) return;
  bool moved = false;
  for (double threshold : options.refine_thresholds_m) {
    KabschEstimatorOptions tight = options.kabsch;
    tight.inlier_threshold_m = threshold;
    const KabschEstimator refiner(q.camera_points, q.world_points, per_pixel, tight);
    Pose candidate = *pose;
    std::vector<size_t> in =
        refineOnInliers(refiner, ransac.refine_iterations, ransac.threads > 0 ? ransac.threads : 1, &candidate);
    if (in.size() < static_cast<size_t>(options.min_inliers)) break;  // too tight: keep the previous stage
    *pose = candidate;
    moved = true;
  }
  if (!moved) return;
  inliers->clear();
  for (size_t i = 0; i < estimator.numData(); ++i)
    if (estimator.isInlier(*pose, i)) inliers->push_back(i);
}

// Inlier counts, mean error, inlier scene points and covariance of the final pose.
void describeInliers(const Query& q, const KabschEstimator& estimator, int per_pixel, const Pose& pose,
                     const std::vector<size_t>& inliers, const PoseCalibration& calibration, RelocalizationResult* r,
                     PointPairs* pairs) {
  r->world_from_camera = pose;
  r->inliers = static_cast<int>(inliers.size());
  r->inlier_ratio = static_cast<double>(r->inliers) / static_cast<double>(q.pixels.size());
  Eigen::Matrix3Xd c(3, r->inliers), w(3, r->inliers);
  double err = 0.0;
  for (int k = 0; k < r->inliers; ++k) {
    int which = 0;
    err += std::sqrt(estimator.residual2(pose, inliers[k], &which));
    c.col(k) = q.camera_points[inliers[k]].cast<double>();
    w.col(k) = q.world_points[inliers[k] * per_pixel + which].cast<double>();
  }
  r->mean_inlier_error_m = r->inliers > 0 ? err / r->inliers : 0.0;
  r->inlier_world_points.resize(r->inliers);
  for (int k = 0; k < r->inliers; ++k) r->inlier_world_points[k] = w.col(k).cast<float>();
  pairs->world = r->inlier_world_points;
  pairs->camera.resize(r->inliers);
  for (int k = 0; k < r->inliers; ++k) pairs->camera[k] = c.col(k).cast<float>();
  if (r->inliers >= 3) setPoseCovariance(rigidPoseCovariance(pose, c, w), calibration, r);
}

// Kabsch in preemptive RANSAC (inlier_threshold_m, hypotheses) on 3-D correspondences (per_pixel world points per
// camera point, the residual takes the nearest), refined on its inliers: the keypoint stage's and the SIFT forest's
// candidate. False (r->failure_reason: stage, then why) without a pose of min_inliers inliers; else *r becomes the
// pose (its figures; r's timings, leaf count and keypoint matches stay) and *pairs its inlier correspondences.
bool kabschStage(const std::string& stage, const std::vector<Eigen::Vector3f>& camera_points,
                 const std::vector<Eigen::Vector3f>& world_points, int per_pixel, double inlier_threshold_m,
                 int hypotheses, int min_inliers, const RgbdRelocalizerOptions& options,
                 const PoseCalibration& calibration, const PosePrior* prior, RelocalizationResult* r,
                 PointPairs* pairs) {
  if (camera_points.size() < static_cast<size_t>(min_inliers)) {
    r->failure_reason = stage + ": " + std::to_string(camera_points.size()) + " correspondences with depth, fewer than " +
                        std::to_string(min_inliers) + " inliers";
    return false;
  }
  KabschEstimatorOptions kabsch = options.kabsch;
  kabsch.inlier_threshold_m = inlier_threshold_m;
  const WithinPrior<KabschEstimator> estimator(prior, camera_points, world_points, per_pixel, kabsch);
  PreemptiveRansacOptions ransac = options.ransac;
  ransac.num_hypotheses = hypotheses;
  ransac.threads = options.threads;
  const auto result = preemptiveRansac(estimator, ransac);
  if (!result.success) {
    r->failure_reason = stage + ": " + result.failure_reason;
    return false;
  }
  if (result.inliers.size() < static_cast<size_t>(min_inliers)) {
    r->failure_reason = stage + ": " + std::to_string(result.inliers.size()) + " inliers, fewer than " +
                        std::to_string(min_inliers);
    return false;
  }
  RelocalizationResult k;
  k.world_from_camera = result.model;
  k.inliers = static_cast<int>(result.inliers.size());
  k.correspondences = static_cast<int>(camera_points.size());
  k.inlier_ratio = static_cast<double>(k.inliers) / static_cast<double>(camera_points.size());
  k.hypotheses = result.hypotheses;
  Eigen::Matrix3Xd c(3, k.inliers), w(3, k.inliers);
  double err = 0.0;
  for (int i = 0; i < k.inliers; ++i) {
    int which = 0;
    err += std::sqrt(estimator.residual2(result.model, result.inliers[i], &which));
    c.col(i) = camera_points[result.inliers[i]].cast<double>();
    w.col(i) = world_points[result.inliers[i] * per_pixel + which].cast<double>();
  }
  k.mean_inlier_error_m = err / k.inliers;
  k.inlier_world_points.resize(k.inliers);
  for (int i = 0; i < k.inliers; ++i) k.inlier_world_points[i] = w.col(i).cast<float>();
  pairs->world = k.inlier_world_points;
  pairs->camera.resize(k.inliers);
  for (int i = 0; i < k.inliers; ++i) pairs->camera[i] = c.col(i).cast<float>();
  setPoseCovariance(rigidPoseCovariance(result.model, c, w), calibration, &k);
  k.covariance *= kKeypointCovarianceScale;
  k.success = true;
  checkPrior(prior, &k);
  if (!k.success) {
    r->failure_reason = stage + ": " + k.failure_reason;
    return false;
  }
  k.timings = r->timings;
  k.leaves_examined = r->leaves_examined;
  k.keypoint_matches = r->keypoint_matches;
  *r = std::move(k);
  return true;
}

// The keypoint stage: the frame's SIFT keypoints matched to the keypoint map, each with a smooth depth at its
// pixel a 3-D correspondence, Kabsch in preemptive RANSAC (options.keypoints.inlier_threshold_m), refined on its
// inliers. False (r->failure_reason saying why) when it gives no pose with keypoint_min_inliers inliers;
// r->keypoint_matches and r->timings.keypoint_ms are set either way.
bool keypointStage(const RgbdFrame& frame, const KeypointMatcher& matcher, const RgbdRelocalizerOptions& options,
                   const PoseCalibration& calibration, const PosePrior* prior, const SiftOptions& sift,
                   RelocalizationResult* r, PointPairs* pairs) {
  const auto t0 = std::chrono::steady_clock::now();
  const KeypointStageOptions& o = options.keypoints;
  r->keypoint_matches = 0;  // it runs
  const auto fail = [&](const std::string& why) {
    r->failure_reason = why;
    r->timings.keypoint_ms = msSince(t0);
    return false;
  };
  SiftKeypoints kp;
  std::vector<KeypointMatch> matches;
  try {  // OpenCV may throw on an odd image: the frame keeps the forest's outcome
    kp = detectRootSift(frame.color, sift);
    matches = matcher.match(kp.root_sift, o.ratio, o.distinct_m);
  } catch (const std::exception& e) {
    return fail(std::string("keypoint stage: ") + e.what());
  }
  std::vector<Eigen::Vector3f> camera_points, world_points;
  for (const KeypointMatch& m : matches) {
    Eigen::Vector3d p;
    if (!keypointCameraPoint(kp.pixels[m.keypoint], frame.depth, frame.camera, frame.camera, kKeypointDepthStep, &p))
      continue;
    camera_points.push_back(p.cast<float>());
    world_points.push_back(matcher.map().positions[m.point]);
  }
  r->keypoint_matches = static_cast<int>(camera_points.size());
  if (camera_points.size() < static_cast<size_t>(o.min_inliers))
    return fail("keypoint stage: " + std::to_string(camera_points.size()) +
                " keypoints matched with depth, fewer than keypoint_min_inliers " + std::to_string(o.min_inliers));
  RelocalizationResult k = *r;
  if (!kabschStage("keypoint stage", camera_points, world_points, 1, o.inlier_threshold_m, o.hypotheses,
                   o.min_inliers, options, calibration, prior, &k, pairs))
    return fail(k.failure_reason);
  k.from_keypoints = true;
  k.timings.keypoint_ms = msSince(t0);
  *r = std::move(k);
  return true;
}

}  // namespace

RelocalizationResult RgbdRelocalizer::relocalize(const RgbdFrame& frame, const PosePrior* prior) const {
  RelocalizationResult r;
  const auto t_start = std::chrono::steady_clock::now();
  Query q;
  if (!sampleQuery(frame, options_, &q, &r)) return r;

  PredictionOptions prediction = options_.prediction;
  prediction.offset_scale = static_cast<float>(frame.camera.fx / forest_->camera().fx);
  prediction.threads = options_.threads;
  std::vector<TreePrediction> predictions;
  PredictionStats stats;
  forest_->predict(frame.color, q.pixels, prediction, &predictions, &stats);
  r.timings.descriptor_ms = stats.descriptor_ms;
  r.timings.forest_ms = stats.forest_ms;
  r.leaves_examined = stats.leaves_examined;
  const int per_pixel = static_cast<int>(forest_->numTrees());
  if (forest_->hasEmptyLeaves() && !keepPredictedPixels(per_pixel, options_.min_inliers, &q, &predictions, &r)) {
    PointPairs none;
    finish(frame, prior, &r, &none);
    r.timings.total_ms = msSince(t_start);
    return r;
  }
  q.world_points.resize(predictions.size());
  for (size_t k = 0; k < predictions.size(); ++k) q.world_points[k] = predictions[k].point;
  if (sift_ && !siftCandidate()) addSiftCorrespondences(frame, *sift_, per_pixel, options_, &q, &r);

  const WithinPrior<KabschEstimator> estimator(prior, q.camera_points, q.world_points, per_pixel, options_.kabsch);
  PreemptiveRansacOptions ransac = options_.ransac;
  ransac.threads = options_.threads;
  const auto result = preemptiveRansac(estimator, ransac);
  if (!takeRansacOutcome(result, t_start, &r)) {
    if (prior && result.hypotheses == 0) r.failure_reason = kNoHypothesisWithinPrior;
    PointPairs none;
    finish(frame, prior, &r, &none);
    r.timings.total_ms = msSince(t_start);
    return r;
  }
  Pose pose = result.model;
  std::vector<size_t> inliers = result.inliers;
  const auto t_refine = std::chrono::steady_clock::now();
  const double ransac_ratio = static_cast<double>(inliers.size()) / static_cast<double>(q.pixels.size());
  if (ransac_ratio < options_.refine_below_inlier_ratio)
    refineTighter(q, per_pixel, options_, ransac, estimator, &pose, &inliers);
  r.timings.refine_ms += msSince(t_refine);
  PointPairs pairs;
  describeInliers(q, estimator, per_pixel, pose, inliers, forest_->poseCalibration(), &r, &pairs);
  r.timings.total_ms = msSince(t_start);
  const double cv_bar = options_.min_inlier_ratio_cv_factor * forest_->poseCalibration().fitted_inlier_ratio_p5;
  if (cv_bar > options_.min_inlier_ratio)
    acceptByInliers(options_.min_inliers, cv_bar, &r, "min_inlier_ratio_cv_factor x the model's cross-validated ratio");
  else
    acceptByInliers(options_.min_inliers, options_.min_inlier_ratio, &r);
  checkPrior(prior, &r);
  finish(frame, prior, &r, &pairs);
  r.timings.total_ms = msSince(t_start);
  return r;
}

void RgbdRelocalizer::runMapRefinement(const RgbdFrame& frame, const PosePrior* prior, RelocalizationResult* r) const {
  if (!map_ || options_.map_refinement.enabled == 0 || !r->success) return;
  const auto t0 = std::chrono::steady_clock::now();
  const Pose before = r->world_from_camera;
  const MapRefinementOutcome o = map_->refine(frame.depth, frame.camera, r->gauss_newton_covariance,
                                              options_.map_refinement, &r->world_from_camera, options_.threads);
  r->map_points = o.points;
  r->map_residual_mm = o.points > 0 ? o.residual_rms_m * 1000.0 : -1.0;
  r->map_refined = o.applied;
  // The refined pose's covariance: the forest's (or the keypoint stage's) calibrated covariance, scaled. The
  // refinement's own, (J^T W J / sigma^2 + prior)^-1, is too confident where the map misses part of the view, with
  // any count of effective points (docs/results.md, "Refined against the training map", the covariance).
  if (o.applied) {
    const Covariance6d scaled = options_.map_refinement.covariance_scale * r->covariance;
    bool keep = true;
    if (prior) {  // the pose passed the prior before the refinement: a move out of it (under its new covariance) is
                  // undone
      RelocalizationResult moved = *r;
      moved.covariance = scaled;
      checkPrior(prior, &moved);
      keep = moved.success;
    }
    if (keep) {
      r->covariance = scaled;
    } else {
      r->world_from_camera = before;
      r->map_refined = false;
    }
  }
  r->timings.map_ms = msSince(t0);
}

void RgbdRelocalizer::runKeypointStage(const RgbdFrame& frame, const PosePrior* prior, RelocalizationResult* r) const {
  const KeypointStageOptions& o = options_.keypoints;
  if (!keypoints_ || o.enabled == 0) return;
  if (r->success && !(r->inlier_ratio < o.below_inlier_ratio)) return;
  RelocalizationResult forest = *r;
  PointPairs pairs;
  if (keypointStage(frame, *keypoints_, options_, forest_->poseCalibration(), prior, SiftOptions{}, r, &pairs)) return;
  // No keypoint pose: the forest's outcome stands, with the stage's figures beside it.
  const std::string why = r->failure_reason;
  const int matches = r->keypoint_matches;
  const double ms = r->timings.keypoint_ms;
  *r = std::move(forest);
  r->keypoint_matches = matches;
  r->timings.keypoint_ms = ms;
  if (!r->success) r->failure_reason += "; " + why;
}

bool RgbdRelocalizer::verifies() const {
  return map_ && options_.verifier.enabled == 1;
}

bool RgbdRelocalizer::siftCandidate() const {
  return sift_stage_ && verifies() && options_.sift_candidate != 0;
}

void RgbdRelocalizer::finish(const RgbdFrame& frame, const PosePrior* prior, RelocalizationResult* r,
                             PointPairs* forest_pairs) const {
  if (verifies()) {
    verify(frame, prior, r, forest_pairs);
  } else {
    runKeypointStage(frame, prior, r);
    runMapRefinement(frame, prior, r);
  }
}

namespace {

double rotationBetweenDeg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(Eigen::Matrix3d(a.linear() * b.linear().transpose())).angle() * 180.0 / M_PI;
}

}  // namespace

void RgbdRelocalizer::verify(const RgbdFrame& frame, const PosePrior* prior, RelocalizationResult* r,
                             PointPairs* forest_pairs) const {
  const PoseVerifierOptions& v = options_.verifier;
  double verify_ms = 0.0;
  const auto agree = [&](const Pose& pose) {
    const auto t = std::chrono::steady_clock::now();
    const MapAgreement a = map_->agreement(frame.depth, frame.camera, pose, v, options_.threads);
    verify_ms += msSince(t);
    return a;
  };
  struct Candidate {
    RelocalizationResult r;
    PointPairs pairs;
    std::string source;
    MapAgreement agreement;
    double score() const { return agreement.share(); }
  };
  std::vector<Candidate> candidates;
  const RelocalizationResult forest = *r;
  if (forest.success)
    candidates.push_back({forest, std::move(*forest_pairs), "forest", agree(forest.world_from_camera)});
  // The keypoint stage: as KeypointStageOptions says, and also when the forest's pose explains too little.
  const KeypointStageOptions& ko = options_.keypoints;
  int keypoint_matches = r->keypoint_matches;
  double keypoint_ms = 0.0;
  std::string keypoint_failure;
  if (keypoints_ && ko.enabled == 1 &&
      (!forest.success || forest.inlier_ratio < ko.below_inlier_ratio ||
       candidates[0].score() < v.keypoints_below_share)) {
    RelocalizationResult k = forest;
    PointPairs pairs;
    const bool ok = keypointStage(frame, *keypoints_, options_, forest_->poseCalibration(), prior, SiftOptions{}, &k,
                                  &pairs);
    keypoint_matches = k.keypoint_matches;
    keypoint_ms = k.timings.keypoint_ms;
    if (ok) {
      const MapAgreement a = agree(k.world_from_camera);
      candidates.push_back({std::move(k), std::move(pairs), "keypoints", a});
    } else {
      keypoint_failure = k.failure_reason;
    }
  }
  // The SIFT forest's own pose, when the forest gives none or a weak one: its keypoints with depth and predictions
  // (as addSiftCorrespondences makes them) in a Kabsch RANSAC of their own, with the keypoint stage's threshold and
  // counts (sift_candidate 1); or the RGB-only pipeline, PnP on its keypoints through its colour camera scaled to the
  // frame's size (2).
  double sift_ms = 0.0;
  std::string sift_failure;
  if (siftCandidate() && (!forest.success || candidates[0].score() < v.sift_below_share)) {
    const auto t = std::chrono::steady_clock::now();
    RelocalizationResult s = forest;
    PointPairs pairs;
    // The SIFT forest's keypoints with depth and their predictions (once each).
    Query sq;
    RelocalizationResult figures;
    RgbdRelocalizerOptions once = options_;
    once.sift_weight = 1;
    const int trees = static_cast<int>(sift_->numTrees());
    addSiftCorrespondences(frame, *sift_, trees, once, &sq, &figures);
    bool ok = false;
    if (options_.sift_candidate == 2) {
      RgbdFrame colour = frame;
      colour.camera = scaledTo(sift_->camera(), frame.color);
      s = sift_stage_->relocalize(colour, prior);
      ok = s.success;
      if (ok) {  // the frame's depth at the keypoints must agree: a reprojection slides where depth does not
        KabschEstimatorOptions kabsch = options_.kabsch;
        kabsch.inlier_threshold_m = ko.inlier_threshold_m;
        const KabschEstimator estimator(sq.camera_points, sq.world_points, trees, kabsch);
        int in_3d = 0;
        for (size_t i = 0; i < estimator.numData(); ++i) in_3d += estimator.isInlier(s.world_from_camera, i);
        if (in_3d < ko.min_inliers) {
          ok = false;
          s.failure_reason = "its PnP pose has " + std::to_string(in_3d) + " keypoints whose depth agrees within " +
                             std::to_string(ko.inlier_threshold_m) + " m, fewer than " +
                             std::to_string(ko.min_inliers);
        }
      }
    } else {
      ok = kabschStage("SIFT forest", sq.camera_points, sq.world_points, trees, ko.inlier_threshold_m, ko.hypotheses,
                       ko.min_inliers, options_, forest_->poseCalibration(), prior, &s, &pairs);
    }
    sift_ms = msSince(t);
    if (ok) {
      const MapAgreement a = agree(s.world_from_camera);
      candidates.push_back({std::move(s), std::move(pairs), "sift", a});
    } else {
      sift_failure = (options_.sift_candidate == 2 ? "SIFT forest: " : "") + s.failure_reason;
    }
  }
  const auto weigh = [](const std::string& source, const Pose& pose, const MapAgreement& a,
                        const RelocalizationResult& c) {
    PoseCandidate w;
    w.source = source;
    w.world_from_camera = pose;
    w.map_share = a.share();
    w.fine_share = a.fineShare();
    w.visibility = a.visibility();
    w.seen_through = a.seenThrough();
    w.inliers = c.inliers;
    w.inlier_ratio = c.inlier_ratio;
    return w;
  };
  // Each candidate refined against the map (its inliers held beside the geometry); the refined pose replaces the
  // unrefined one only when the map explains more of the frame at it.
  const auto t_map = std::chrono::steady_clock::now();
  const double verify_before_map = verify_ms;
  std::vector<PoseCandidate> weighed;
  for (Candidate& c : candidates) {
    weighed.push_back(weigh(c.source, c.r.world_from_camera, c.agreement, c.r));
    if (options_.map_refinement.enabled == 0 || c.agreement.fineShare() < v.refine_above_fine_share) continue;
    Pose refined = c.r.world_from_camera;
    const MapRefinementOutcome o = map_->refine(frame.depth, frame.camera, c.r.gauss_newton_covariance,
                                                options_.map_refinement, &refined, options_.threads, &c.pairs);
    c.r.map_points = o.points;
    c.r.map_residual_mm = o.points > 0 ? o.residual_rms_m * 1000.0 : -1.0;
    if (!o.applied) continue;
    const MapAgreement a = agree(refined);
    weighed.push_back(weigh(c.source + " refined", refined, a, c.r));
    if (!(a.fineShare() >= c.agreement.fineShare() + v.refine_margin)) continue;
    RelocalizationResult moved = c.r;
    moved.world_from_camera = refined;
    moved.covariance = options_.map_refinement.covariance_scale * c.r.covariance;
    if (prior) {  // a refinement out of the prior (which the pose before it passed) is not taken
      checkPrior(prior, &moved);
      if (!moved.success) continue;
    }
    moved.map_refined = true;
    c.r = std::move(moved);
    c.agreement = a;
  }
  const double map_ms = msSince(t_map) - (verify_ms - verify_before_map);
  // The best candidate, refused when it explains too little or one that disagrees with it explains nearly as much.
  const Candidate* best = nullptr;
  for (const Candidate& c : candidates)
    if (!best || c.score() > best->score()) best = &c;
  std::string refusal;
  if (best && best->score() < v.min_share) {
    std::ostringstream m;
    m.precision(2);
    m << "the verifier: the map explains " << 100.0 * best->score() << " % of the frame at the best pose ("
      << best->source << "), below verifier_min_share " << 100.0 * v.min_share << " %";
    refusal = m.str();
  } else if (best && best->score() < v.weak_share && best->r.inlier_ratio < v.weak_inlier_ratio) {
    std::ostringstream m;
    m.precision(2);
    m << "the verifier: the map explains " << 100.0 * best->score() << " % of the frame at the best pose ("
      << best->source << "), below verifier_weak_share " << 100.0 * v.weak_share << " %, and its inlier ratio "
      << best->r.inlier_ratio << " is below verifier_weak_inlier_ratio " << v.weak_inlier_ratio;
    refusal = m.str();
  } else if (best) {
    for (const Candidate& c : candidates) {
      if (&c == best) continue;
      const double dt = (c.r.world_from_camera.translation() - best->r.world_from_camera.translation()).norm();
      const double dr = rotationBetweenDeg(c.r.world_from_camera, best->r.world_from_camera);
      if ((dt > v.disagree_m || dr > v.disagree_deg) && c.score() >= v.disagree_share * best->score()) {
        std::ostringstream m;
        m.precision(3);
        m << "the verifier: the " << best->source << " and " << c.source << " poses disagree (" << 100.0 * dt
          << " cm, " << dr << " deg) and the map explains both (" << 100.0 * best->score() << " and "
          << 100.0 * c.score() << " % of the frame)";
        refusal = m.str();
      }
    }
  }
  const StageTimings timings = r->timings;
  const int64_t leaves = r->leaves_examined;
  if (best) {
    const double best_share = best->score();
    const std::string best_source = best->source + (best->r.map_refined ? " refined" : "");
    *r = best->r;
    r->map_share = best_share;
    for (PoseCandidate& w : weighed) w.chosen = w.source == best_source && refusal.empty();
    if (!refusal.empty()) {
      r->success = false;
      r->failure_reason = refusal;
    } else if (v.covariance_share > 0.0 && best_share < v.covariance_share) {
      const double f = v.covariance_share / std::max(best_share, 1e-3);
      r->covariance *= f * f;
    }
  } else {
    r->success = false;
    if (!keypoint_failure.empty()) r->failure_reason += "; " + keypoint_failure;
    if (!sift_failure.empty()) r->failure_reason += "; " + sift_failure;
  }
  r->candidates = std::move(weighed);
  r->timings = timings;
  r->leaves_examined = leaves;
  r->keypoint_matches = keypoint_matches;
  r->timings.keypoint_ms = keypoint_ms;
  r->timings.sift_ms = sift_ms;
  r->timings.map_ms = std::max(0.0, map_ms);
  r->timings.verify_ms = verify_ms;
}

}  // namespace btrf
