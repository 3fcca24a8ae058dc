// btrf_train: trains a backtracking regression forest on an RGB-D dataset and writes the model file.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <memory>

#include <omp.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include "btrf/dataset/cambridge.h"
#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/forest/trainer.h"
#include "btrf/learning/model_builder.h"
#include "btrf/map/map_cloud.h"
#include "btrf/map/map_refinement.h"
#include "btrf/pipeline/calibration.h"
#include "btrf/pipeline/model_loader.h"
#include "btrf/pipeline/model.h"
#include "btrf/pipeline/options.h"
#include "btrf/rgb/keypoint_matching.h"
#include "btrf/rgb/label_triangulation.h"
#include "btrf/rgb/rgb_forest.h"
#include "btrf/rgb/rgb_model_file.h"
#include "btrf/rgb/rgb_sfm.h"
#include "common/cli.h"
#include "common/dataset_flags.h"
#include "common/registration_estimate.h"
#ifdef BTRF_HAVE_BAG
#include "ros/bag_flags.h"
#endif

namespace {

const char* kUsage =
    "usage: btrf_train --dataset DIR [--split FILE] --out MODEL [options]\n"
    "       btrf_train --bag BAG --out MODEL [bag options] [options]   (a driver + SLAM recording)\n"
    "%s"
    "%s"
    "  --out MODEL          model file to write (refuses to replace an existing file without --force)\n"
    "  --mode MODE          rgbd (default): the RGB-D forest; rgb: the RGB-only SIFT forest (labels from the\n"
    "                       depth of the training frames; test frames need no depth), see below\n"
    "  --trees N            number of trees T (default 5)\n"
    "  --frames-per-tree N  training frames per tree, capped by the dataset (default 500)\n"
    "  --pixels N           training pixels per frame (default 1000; the paper: 5000)\n"
    "  --max-depth N        maximum tree depth (default 25)\n"
    "  --lmax N             L_max: depth above which the sample-balance objective is used; 0 = UBRF (default 8)\n"
    "  --features N         candidate features per node (default 32)\n"
    "  --thresholds N       candidate thresholds per feature (default 16)\n"
    "  --min-samples N      minimum samples per leaf (default 16)\n"
    "  --max-offset PM      feature offset range, pixel-metres (default 130)\n"
    "  --leaf-mode M         leaf position: densest mode of the samples within M metres (default 0.05; 0: their mean, "
    "as in the paper)\n"
    "  --augment-views N    also train on N virtual views of each frame from cameras rotated about its centre\n"
    "                       (default 0; 1 doubles the training time and the model; docs/results.md, \"View\n"
    "                       augmentation\")\n"
    "  --augment-roll DEG   their rotation about the optical axis, uniform in [-DEG, DEG] (default 20)\n"
    "  --augment-tilt DEG   and about the camera's x and y axes (default 10)\n"
    "  --seed S             master seed (default 1); same seed, same model bytes\n"
    "  --threads N          threads (default: all cores)\n"
    "  --write-dataset DIR  with --bag: also write the keyframes as a flat dataset folder (btrf_bag_to_dataset)\n"
    "  --keypoint-map 0|1   RGB-D: keep the SIFT keypoints of the training keyframes (5 cm or 5 deg apart) with\n"
    "                       their scene points in the model, for the keypoint stage of far views (default 1;\n"
    "                       docs/results.md, \"Keypoints matched to the training keyframes\")\n"
    "  --sift-forest 0|1    RGB-D: also train the RGB-only pipeline's SIFT forest on the same frames (their depth at\n"
    "                       the keypoints, registered as the model's) and write it beside the model (MODEL without\n"
    "                       .btrf + .sift.btrf): the verifier weighs its pose too (sift_candidate; default 0; 1-3 min\n"
    "                       more on 2 cores; docs/method.md, \"The verifier\")\n"
    "  --map-voxel M        also write the scene as a point cloud beside the model (MODEL without .btrf +\n"
    "                       .map.pcd: the training frames' depth, voxel-filtered to M metres; the node publishes it "
    "on\n"
    "                       ~map_cloud); default 0.02, 0: no map\n"
    "  --calibration-folds N  pose covariance calibration by cross-validation on the training frames "
    "(docs/method.md):\n"
    "                       in N of the --calibration-blocks blocks in turn, the centre --calibration-run frames\n"
    "                       are left out and relocalized by a forest trained on all the others (default 3 folds;\n"
    "                       0: none, the model gets the documented default fit)\n"
    "  --calibration-blocks N  contiguous blocks the training frames are cut into (default 5)\n"
    "  --calibration-run N  frames left out per fold (default 40). RGB-only (--mode rgb, not from --colmap/--nvm):\n"
    "                       every block is a fold and runs are 48 frames (defaults 5 and 48: PnP errors grow\n"
    "                       faster with the distance to the training views); 0 folds: the RGB default fit\n"
    "  --placement X,Y,Z,QX,QY,QZ,QW  also write MODEL without .btrf + .placement.yaml: where the model's world frame\n"
    "                       lies in the map frame of a set of models (btrf_evaluate --model A --model B, the node's\n"
    "                       model: \"a.btrf,b.btrf\"; metres and a unit quaternion; docs/tools.md)\n"
    "  --force              replace an existing model file (and the --write-dataset folder)\n"
    "  --quiet              no progress output\n"
    "RGB-only mode (--mode rgb): --trees, --max-depth, --lmax, --features, --min-samples, --seed, --threads as\n"
    "above (defaults 5, 32, 12, 16, 1), and\n"
    "  --dims N             descriptor size: PCA of RootSIFT to N dimensions, 128 = RootSIFT as is (default 64)\n"
    "  --min-spread M       below L_max, nodes whose samples lie within M metres become leaves (default 0.03)\n"
    "  --max-samples N      training samples per tree, a random subset (default 0: all)\n"
    "  --max-keypoints N    SIFT keypoints per frame, the strongest (default 0: all)\n"
    "  --sift-scale S       resize images by S before SIFT, training and query alike (default 1)\n"
    "  --triangulate N      refine each depth label by the rays of the keypoints it matches in up to N nearby\n"
    "                       training frames, the depth as a prior (default 6; 0: the depth labels as they are)\n"
    "  --triangulate-radius PX  guided matching radius around the label's projection (default 12)\n"
    "  --triangulate-depth-sigma F  prior on the depth label, sigma = F x depth (default 0.02)\n"
    "  --point-map          keep every training keypoint's point and descriptor in the model (about 80 bytes\n"
    "                       each) for the guided second stage at query time (guided_radius_px; default off)\n"
    "  --colmap DIR         train from a COLMAP text model (cameras.txt, images.txt, points3D.txt) instead of\n"
    "                       RGB-D frames: keypoints take the 3D point projected within 1 px (needs --images)\n"
    "  --images DIR         folder the COLMAP (or NVM) image names are relative to\n"
    "  --nvm FILE           train from a VisualSfM model (Cambridge Landmarks reconstruction.nvm) the same way;\n"
    "                       --images defaults to its folder; a .jpg name that is missing is read as .png\n"
    "  --depth-fx --depth-fy --depth-cx --depth-cy  look the depth up through this projection of the depth\n"
    "                       image (default: the colour camera's, i.e. at the keypoint's own pixel, as if registered;\n"
    "                       on 7-Scenes redkitchen that measured better than the depth camera's 585 px)\n";

int runRgb(const btrf::cli::Flags& flags);

const char* bagHelp() {
#ifdef BTRF_HAVE_BAG
  return btrf::bag::bagFlagsHelp();
#else
  return "  --bag BAG            (this build has no ROS: btrf_train --bag needs -DBTRF_WITH_ROS=ON)\n";
#endif
}

// --bag: the keyframes of a recording, the camera pose of each from tf (ros/bag_reader.h); --write-dataset DIR
// writes them as a flat folder too. The RGB forest reads that folder (a temporary one without --write-dataset).
std::vector<btrf::RgbdFrame> framesFromBag(const btrf::cli::Flags& flags, btrf::CameraModel* camera,
                                           std::string* dataset_dir) {
#ifdef BTRF_HAVE_BAG
  using namespace btrf;
  const bag::BagReaderOptions o = bag::bagReaderOptions(flags);
  bag::BagReadSummary summary;
  bag::BagFrames frames =
      bag::readBagWithProgress("btrf_train", flags.required("bag"), o, flags.has("quiet"), &summary);
  *camera = frames.camera;
  if (dataset_dir && !dataset_dir->empty()) bag::writeBagDataset(frames, *dataset_dir, flags.has("force"));
  return std::move(frames.frames);
#else
  (void)flags;
  (void)camera;
  (void)dataset_dir;
  throw btrf::Error("this btrf_train was built without ROS (-DBTRF_WITH_ROS=OFF): --bag is not available");
#endif
}
int trainAndSaveRgb(const btrf::RgbSampleSet& samples, const btrf::CameraModel& camera,
                    const btrf::RgbTrainingOptions& o, const std::string& out,
                    const btrf::PoseCalibration& calibration = btrf::PoseCalibration::defaultRgbFit());

// The flags both forests' training options share (the same member names in TrainingOptions and
// RgbTrainingOptions).
template <typename Options>
void readSharedTrainingFlags(const btrf::cli::Flags& flags, Options* o) {
  o->num_trees = flags.integer("trees", o->num_trees);
  o->max_depth = flags.integer("max-depth", o->max_depth);
  o->balance_depth = flags.integer("lmax", o->balance_depth);
  o->num_features = flags.integer("features", o->num_features);
  o->min_samples_leaf = flags.integer("min-samples", o->min_samples_leaf);
  o->seed = static_cast<uint64_t>(flags.integer("seed", static_cast<int>(o->seed)));
  o->threads = flags.integer("threads", 0);
}

// The RGB-D forest's training options from the flags (defaults: TrainingOptions).
btrf::TrainingOptions rgbdTrainingOptions(const btrf::cli::Flags& flags) {
  using namespace btrf;
  TrainingOptions o;
  readSharedTrainingFlags(flags, &o);
  o.frames_per_tree = flags.integer("frames-per-tree", o.frames_per_tree);
  o.pixels_per_frame = flags.integer("pixels", o.pixels_per_frame);
  o.num_thresholds = flags.integer("thresholds", o.num_thresholds);
  o.max_offset_pm = static_cast<float>(flags.number("max-offset", o.max_offset_pm));
  o.leaf_mode_radius_m = flags.number("leaf-mode", o.leaf_mode_radius_m);
  o.augmentation.views = flags.integer("augment-views", o.augmentation.views);
  o.augmentation.roll_deg = flags.number("augment-roll", o.augmentation.roll_deg);
  o.augmentation.tilt_deg = flags.number("augment-tilt", o.augmentation.tilt_deg);
  o.validate();
  return o;
}

// The --calibration-* flags over `defaults`.
btrf::CalibrationOptions calibrationOptions(const btrf::cli::Flags& flags, const btrf::CalibrationOptions& defaults) {
  btrf::CalibrationOptions c = defaults;
  c.folds = flags.integer("calibration-folds", c.folds);
  c.blocks = flags.integer("calibration-blocks", c.blocks);
  c.run = flags.integer("calibration-run", c.run);
  c.validate();
  return c;
}

void printCalibration(const btrf::CalibrationReport& report, bool rgb) {
  const btrf::PoseCalibration& k = report.calibration;
  std::printf(
      "btrf_train: pose calibration from %d held-out poses (%.1f s): effective inliers %.1f, rotation floor %.2f "
      "deg; on them median position NEES %.2f (calibrated: 2.37), %.1f %% inside the 95 %% ellipsoid\n",
      report.poses, report.seconds, k.effective_inliers, k.floor_rotation_deg, k.fitted_median_position_nees,
      k.fitted_inside_95_pct);
  if (k.fitted_inlier_ratio_p5 <= 0.0)
    std::printf("btrf_train: %d of them within 5 cm / 5 deg: too few for a cross-validated acceptance bar\n",
                report.correct_poses);
  else if (rgb)
    std::printf(
        "btrf_train: %d of them within 5 cm / 5 deg, inlier count 5th percentile %.0f (a pose with fewer inliers "
        "than rgb_min_inliers_cv_factor x this is rejected: %.0f with the default factor)\n",
        report.correct_poses, k.fitted_inliers_p5,
        std::ceil(btrf::RgbRelocalizerOptions{}.min_inliers_cv_factor * k.fitted_inliers_p5));
  else
    std::printf(
        "btrf_train: %d of them within 5 cm / 5 deg, inlier ratio 5th percentile %.3f (a pose below "
        "min_inlier_ratio_cv_factor x this is rejected: %.3f with the default factor)\n",
        report.correct_poses, k.fitted_inlier_ratio_p5,
        btrf::RgbdRelocalizerOptions{}.min_inlier_ratio_cv_factor * k.fitted_inlier_ratio_p5);
}

void warnCalibrationFailed(const std::string& why) {
  std::fprintf(stderr, "btrf_train: warning: pose calibration failed (%s); the model gets the default fit\n",
               why.c_str());
}

// The RGB-only model's calibration by cross-validation, run(options, progress) (pipeline/calibration.h); the
// default fit when it is off or finds too few poses (with a warning: the model is still written).
template <typename Run>
btrf::PoseCalibration calibrateWithProgress(const btrf::cli::Flags& flags, bool quiet, bool rgb,
                                            const btrf::PoseCalibration& fallback,
                                            const btrf::CalibrationOptions& defaults, const Run& run) {
  using namespace btrf;
  const CalibrationOptions c = calibrationOptions(flags, defaults);
  if (c.folds == 0) return fallback;
  try {
    const std::function<void(const std::string&)> progress = [&](const std::string& m) {
      if (!quiet) std::fprintf(stderr, "btrf_train: calibration %s\n", m.c_str());
    };
    const CalibrationReport report = run(c, progress);
    printCalibration(report, rgb);
    return report.calibration;
  } catch (const Error& e) {
    warnCalibrationFailed(e.what());
    return fallback;
  }
}

int run(int argc, char** argv) {
  using namespace btrf;
  std::set<std::string> known = cli::datasetFlagNames();
  for (const char* f : {"out",
                        "trees",
                        "frames-per-tree",
                        "pixels",
                        "max-depth",
                        "lmax",
                        "features",
                        "thresholds",
                        "min-samples",
                        "max-offset",
                        "leaf-mode",
                        "seed",
                        "threads",
                        "force",
                        "quiet",
                        "help",
                        "mode",
                        "dims",
                        "min-spread",
                        "max-samples",
                        "max-keypoints",
                        "depth-fx",
                        "depth-fy",
                        "depth-cx",
                        "depth-cy",
                        "sift-scale",
                        "colmap",
                        "images",
                        "nvm",
                        "write-dataset",
                        "map-voxel",
                        "keypoint-map",
                        "sift-forest",
                        "calibration-folds",
                        "calibration-blocks",
                        "calibration-run",
                        "triangulate",
                        "triangulate-radius",
                        "triangulate-depth-sigma",
                        "point-map",
                        "augment-views",
                        "augment-roll",
                        "augment-tilt",
                        "placement"})
    known.insert(f);
#ifdef BTRF_HAVE_BAG
  for (const std::string& f : bag::bagFlagNames()) known.insert(f);
#else
  known.insert("bag");
#endif
  const cli::Flags flags(argc, argv, known, {"force", "quiet", "help", "point-map"});
  if (flags.has("help")) {
    std::printf(kUsage, cli::datasetFlagsHelp(), bagHelp());
    return 0;
  }
  const std::string out = flags.required("out");
  if (std::filesystem::exists(out) && !flags.has("force")) throw Error(out + " exists; pass --force to replace it");
  // --placement: parsed (and its file checked) before any training; written once the model is.
  std::optional<Pose> placement;
  if (flags.has("placement")) {
    placement = parsePlacement(flags.str("placement"), "--placement");
    if (std::filesystem::exists(placementPathFor(out)) && !flags.has("force"))
      throw Error(placementPathFor(out) + " (the placement beside the model) exists; pass --force to replace it");
  }
  struct PlacementWriter {  // after the mode's run returns: the model is written
    const std::optional<Pose>& placement;
    const std::string& out;
    int operator()(int rc) const {
      if (rc == 0 && placement) {
        writePlacement(placementPathFor(out), *placement);
        std::printf("btrf_train: %s: map_from_model written\n", placementPathFor(out).c_str());
      }
      return rc;
    }
  } const with_placement{placement, out};
  const std::string mode = flags.str("mode", "rgbd");
  const cli::RegistrationChoice registration = cli::registrationChoice(flags);
  if (flags.has("bag") && registration == cli::RegistrationChoice::kGiven)
    throw Error("--register-depth applies to --dataset only (a driver's depth_registered topic is registered already)");
  if (mode == "rgb") return with_placement(runRgb(flags));
  if (mode != "rgbd") throw Error("--mode must be rgbd or rgb (got " + mode + ")");
  if (flags.has("bag") && flags.has("dataset")) throw Error("--bag and --dataset exclude each other");
  if (flags.has("write-dataset") && !flags.has("bag")) throw Error("--write-dataset applies to --bag only");
  const std::string dir = flags.has("bag") ? flags.required("bag") : flags.required("dataset");
  for (const char* f : {"dims", "min-spread", "max-samples", "max-keypoints", "depth-fx", "depth-fy", "depth-cx",
                        "depth-cy", "sift-scale", "colmap", "images", "nvm", "triangulate", "triangulate-radius",
                        "triangulate-depth-sigma", "point-map"})
    if (flags.has(f)) throw Error(std::string("--") + f + " applies to --mode rgb only");

  // Flags -> recipe -> builder (learning/model_builder.h), as live learning builds its models.
  ModelRecipe recipe;
  recipe.training = rgbdTrainingOptions(flags);
  const TrainingOptions& o = recipe.training;
  const int keypoint_flag = flags.integer("keypoint-map", 1);
  if (keypoint_flag != 0 && keypoint_flag != 1) throw Error("--keypoint-map must be 0 or 1");
  recipe.keypoint_map = keypoint_flag == 1;
  const int sift_flag = flags.integer("sift-forest", 0);
  if (sift_flag != 0 && sift_flag != 1) throw Error("--sift-forest must be 0 or 1");
  recipe.sift_forest = sift_flag == 1;
  const std::string sift_path = siftForestPathFor(out);
  if (recipe.sift_forest && std::filesystem::exists(sift_path) && !flags.has("force"))
    throw Error(sift_path + " (the SIFT forest beside the model) exists; pass --force to replace it");
  if (o.threads > 0) omp_set_num_threads(o.threads);
  const bool quiet = flags.has("quiet");
  recipe.map.voxel_m = flags.number("map-voxel", recipe.map.voxel_m);
  const bool write_map = recipe.map.voxel_m != 0.0;
  const std::string map_path = mapPathFor(out);
  if (write_map && std::filesystem::exists(map_path) && !flags.has("force"))
    throw Error(map_path + " (the map beside the model) exists; pass --force to replace it, or --map-voxel 0");
  recipe.calibration = calibrationOptions(flags, CalibrationOptions{});
  recipe.relocalizer = PipelineOptions{}.rgbd;
  recipe.validate();

  const auto t0 = std::chrono::steady_clock::now();
  std::vector<RgbdFrame> usable;
  std::string format = "bag";
  std::string registration_report;
  if (flags.has("bag")) {
    CameraModel camera;
    std::string write_dir = flags.str("write-dataset");
    usable = framesFromBag(flags, &camera, &write_dir);
  } else {
    DatasetOptions dataset_options = cli::datasetOptions(flags);
    if (registration == cli::RegistrationChoice::kAuto)
      dataset_options =
          cli::withAutoRegistration("btrf_train", "training frames", dir, flags, dataset_options, &registration_report);
    if (dataset_options.register_depth && registration == cli::RegistrationChoice::kAuto)
      registration_report += "; stored in the model (--register-depth none: depth used as registered)";
    const Dataset dataset = openDataset(dir, dataset_options);
    usable = loadFramesWithPose(dataset);
    format = toString(dataset.format);
    recipe.depth_registration = dataset.registration;
  }
  const double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!quiet)
    std::fprintf(stderr, "btrf_train: %zu frames with pose from %s (%s), loaded in %.1f s\n", usable.size(),
                 dir.c_str(), format.c_str(), load_s);

  if (o.augmentation.views > 0 && !quiet)
    std::fprintf(stderr, "btrf_train: %d rotated views of each frame (roll within %.0f deg, tilt within %.0f deg): "
                 "%zu frames in all\n", o.augmentation.views, o.augmentation.roll_deg, o.augmentation.tilt_deg,
                 usable.size() * static_cast<size_t>(1 + o.augmentation.views));
  // Progress on stderr: on a terminal the current tree level is rewritten in place; in a log, one line per
  // finished tree; a line per later stage.
  const bool tty = ::isatty(2);
  BuildHooks hooks;
  hooks.progress = [&](const BuildProgress& b) {
    if (quiet || b.stage == "done") return;
    if (b.stage != "forest") {
      std::fprintf(stderr, "btrf_train: %s\n", b.message.c_str());
      return;
    }
    const TrainingProgress& p = b.training;
    if (p.stage == "level" && tty)
      std::fprintf(stderr, "\r  tree %d/%d: depth %2d, %8lld nodes, %.1f s   ", p.tree + 1, p.num_trees, p.depth,
                   static_cast<long long>(p.nodes), p.seconds);
    else if (p.stage == "leaves")
      std::fprintf(stderr, "%s  tree %d/%d: done, %lld nodes, %lld samples, depth %d, %.1f s          \n",
                   tty ? "\r" : "", p.tree + 1, p.num_trees, static_cast<long long>(p.nodes),
                   static_cast<long long>(p.samples), p.depth, p.seconds);
  };
  BuildReport report;
  // Every part is built before anything is written: a failure leaves no model without its companions.
  const Model model = buildModel(usable, recipe, hooks, &report);
  if (report.calibration)
    printCalibration(*report.calibration, false);
  else if (!report.calibration_error.empty())
    warnCalibrationFailed(report.calibration_error);
  saveModel(model, out, flags.has("force"));
  if (model.sift)
    std::printf("btrf_train: %s: SIFT forest, %d trees, %d-d descriptors, %lld leaves, %.1f s, %.1f MB\n",
                sift_path.c_str(), model.sift->numTrees(), model.sift->dims(),
                static_cast<long long>(report.sift.leaves), report.sift_s, std::filesystem::file_size(sift_path) / 1e6);
  const TrainingSummary& summary = report.training;
  std::printf(
      "btrf_train: %s: %d trees, %lld nodes, %lld leaves, max depth %d, %lld samples, %.1f s training, "
      "%.1f MB\n",
      out.c_str(), o.num_trees, static_cast<long long>(summary.nodes), static_cast<long long>(summary.leaves),
      summary.max_depth, static_cast<long long>(summary.samples), summary.seconds,
      std::filesystem::file_size(out) / 1e6);
  if (!registration_report.empty()) std::printf("%s\n", registration_report.c_str());
  if (model.map)
    std::printf("btrf_train: %s: %zu points (voxel %.3f m) from %lld frames, %.1f s\n", map_path.c_str(),
                report.map_points, recipe.map.voxel_m, static_cast<long long>(report.map_frames), report.map_s);
  if (!report.map_warning.empty())
    std::fprintf(stderr, "%s\n", mapNotRefinedWarning(map_path, report.map_warning).c_str());
  return with_placement(0);
}

// The RGB forest's training options from the flags (defaults: RgbTrainingOptions).
btrf::RgbTrainingOptions rgbTrainingOptions(const btrf::cli::Flags& flags) {
  using namespace btrf;
  RgbTrainingOptions o;
  readSharedTrainingFlags(flags, &o);
  o.descriptor_dims = flags.integer("dims", o.descriptor_dims);
  o.min_spread_m = flags.number("min-spread", o.min_spread_m);
  o.max_samples_per_tree = flags.integer("max-samples", o.max_samples_per_tree);
  o.sift.max_keypoints = flags.integer("max-keypoints", o.sift.max_keypoints);
  o.sift.image_scale = flags.number("sift-scale", o.sift.image_scale);
  o.point_map = flags.has("point-map");
  o.triangulation.neighbours = flags.integer("triangulate", o.triangulation.neighbours);
  o.triangulation.search_radius_px = flags.number("triangulate-radius", o.triangulation.search_radius_px);
  o.triangulation.depth_sigma_fraction = flags.number("triangulate-depth-sigma", o.triangulation.depth_sigma_fraction);
  o.validate();
  return o;
}

// --colmap or --nvm: training samples from an SfM model's images and points.
int trainRgbFromSfm(const btrf::cli::Flags& flags, const btrf::RgbTrainingOptions& o, const std::string& out) {
  using namespace btrf;
  const bool quiet = flags.has("quiet");
  if (flags.has("dataset") || (flags.has("colmap") && flags.has("nvm")))
    throw Error("--colmap, --nvm and --dataset exclude each other");
  for (const char* f : {"calibration-folds", "calibration-blocks", "calibration-run"})
    if (flags.has(f))
      throw Error(std::string("--") + f + " needs frames with depth (--dataset or --bag); an SfM model gets the " +
                  "default calibration");
  SfmModel model;
  std::string source, images;
  if (flags.has("colmap")) {
    source = flags.required("colmap");
    model = readColmapText(source);
    images = flags.required("images");
  } else {
    source = flags.required("nvm");
    images = flags.str("images", std::filesystem::path(source).parent_path().string());
    model = openNvm(source, images);
  }
  CameraModel camera;
  const RgbSampleSet samples = rgbSamplesFromSfmModel(model, images, o, &camera);
  if (!quiet)
    std::fprintf(stderr, "btrf_train: SfM model %s: %zu images, %zu points: %lld keypoints, %zu within 1 px\n",
                 source.c_str(), model.images.size(), model.points.size(), static_cast<long long>(samples.keypoints),
                 samples.world.size());
  return trainAndSaveRgb(samples, camera, o, out);
}

// A folder under the system's temporary directory, removed with its contents on destruction.
class TemporaryFolder {
 public:
  TemporaryFolder() = default;
  TemporaryFolder(const TemporaryFolder&) = delete;
  TemporaryFolder& operator=(const TemporaryFolder&) = delete;
  ~TemporaryFolder() {
    std::error_code ec;
    if (!path_.empty()) std::filesystem::remove_all(path_, ec);
  }
  // A fresh path (not created: writeBagDataset creates it).
  std::string make() {
    std::string templ = (std::filesystem::temp_directory_path() / "btrf_train_XXXXXX").string();
    if (!::mkdtemp(templ.data())) throw btrf::Error("cannot create a temporary folder in " + templ);
    std::filesystem::remove(templ);
    path_ = templ;
    return path_;
  }

 private:
  std::string path_;
};

// --mode rgb: SIFT samples with depth labels from every training frame, then the RGB forest.
int runRgb(const btrf::cli::Flags& flags) {
  using namespace btrf;
  for (const char* f : {"frames-per-tree", "pixels", "thresholds", "max-offset", "leaf-mode", "keypoint-map"})
    if (flags.has(f)) throw Error(std::string("--") + f + " applies to the RGB-D forest only");
  const std::string out = flags.required("out");
  const RgbTrainingOptions o = rgbTrainingOptions(flags);
  if (o.threads > 0) omp_set_num_threads(o.threads);
  const bool quiet = flags.has("quiet");

  const auto t0 = std::chrono::steady_clock::now();
  // --register-depth auto: the RGB forest reads the depth at the keypoint's pixel (registering measured worse:
  // docs/results.md, "Depth registered to colour").
  if (cli::registrationChoice(flags) == cli::RegistrationChoice::kGiven) {
    if (flags.has("colmap") || flags.has("nvm"))
      throw Error("--register-depth applies to --dataset only (--colmap and --nvm labels need no depth lookup)");
    for (const char* f : {"depth-fx", "depth-fy", "depth-cx", "depth-cy"})
      if (flags.has(f))
        throw Error(std::string("--") + f +
                    " and --register-depth exclude each other: the registered depth is read at "
                    "the keypoint's own pixel");
  }
  if (flags.has("colmap") || flags.has("nvm")) return trainRgbFromSfm(flags, o, out);
  TemporaryFolder temporary;
  std::string dir;
  if (flags.has("bag")) {
    if (flags.has("dataset")) throw Error("--bag and --dataset exclude each other");
    dir = flags.str("write-dataset");
    if (dir.empty()) dir = temporary.make();
    CameraModel camera;
    framesFromBag(flags, &camera, &dir);
  } else {
    if (flags.has("write-dataset")) throw Error("--write-dataset applies to --bag only");
    dir = flags.required("dataset");
  }
  const Dataset dataset = openDataset(dir, cli::datasetOptions(flags));
  CameraModel depth_camera = dataset.camera;
  depth_camera.fx = flags.number("depth-fx", depth_camera.fx);
  depth_camera.fy = flags.number("depth-fy", depth_camera.fy);
  depth_camera.cx = flags.number("depth-cx", depth_camera.cx);
  depth_camera.cy = flags.number("depth-cy", depth_camera.cy);
  depth_camera.validate();
  size_t usable = 0;
  for (const FrameRecord& f : dataset.frames) usable += f.has_pose;
  LabelTriangulationStats triangulation;
  const RgbSampleSet samples = rgbSamplesFromDataset(dataset, depth_camera, o, &triangulation);
  const double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!quiet) {
    std::fprintf(stderr,
                 "btrf_train: %zu frames with pose from %s (%s): %lld keypoints, %zu with valid depth, %.1f s\n",
                 usable, dir.c_str(), toString(dataset.format).c_str(), static_cast<long long>(samples.keypoints),
                 samples.world.size(), load_s);
    if (o.triangulation.neighbours > 0)
      std::fprintf(stderr,
                   "btrf_train: labels triangulated over up to %d neighbour frames: %lld of %lld (%.1f %%), %.2f rays "
                   "each, median shift from the depth label %.2f cm\n",
                   o.triangulation.neighbours, static_cast<long long>(triangulation.refined),
                   static_cast<long long>(triangulation.samples),
                   triangulation.samples ? 100.0 * triangulation.refined / triangulation.samples : 0.0,
                   triangulation.refined ? static_cast<double>(triangulation.observations) / triangulation.refined : 0.0,
                   100.0 * triangulation.median_shift_m);
  }
  const PoseCalibration calibration = calibrateWithProgress(
      flags, quiet, true, PoseCalibration::defaultRgbFit(), CalibrationOptions::rgb(),
      [&](const CalibrationOptions& c, auto progress) {
        return calibrateRgbByCrossValidation(dataset, depth_camera, o, PipelineOptions{}.rgb, c, progress);
      });
  return trainAndSaveRgb(samples, dataset.camera, o, out, calibration);
}

int trainAndSaveRgb(const btrf::RgbSampleSet& samples, const btrf::CameraModel& camera,
                    const btrf::RgbTrainingOptions& o, const std::string& out,
                    const btrf::PoseCalibration& calibration) {
  using namespace btrf;
  RgbTrainingSummary summary;
  RgbForest forest = trainRgbForest(samples, camera, o, &summary);
  forest.setPoseCalibration(calibration);
  saveRgbForest(forest, out);
  const auto size = std::filesystem::file_size(out);
  std::printf(
      "btrf_train: %s: RGB model, %d trees, %d-d descriptors, %lld nodes, %lld leaves, max depth %d, %lld samples, "
      "%.1f s training, %.1f MB\n",
      out.c_str(), o.num_trees, forest.dims(), static_cast<long long>(summary.nodes),
      static_cast<long long>(summary.leaves), summary.max_depth, static_cast<long long>(summary.samples),
      summary.seconds, size / 1e6);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_train", run, argc, argv);
}
