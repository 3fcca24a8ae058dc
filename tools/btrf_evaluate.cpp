// btrf_evaluate: relocalizes every frame of a dataset with a trained model and reports the accuracy
// (the 7-Scenes way), the time per stage, a per-frame CSV, JSON, and PNG plots.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <sstream>

#include <omp.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include "btrf/dataset/cambridge.h"
#include "btrf/dataset/dataset.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/pipeline/model_loader.h"
#include "btrf/pipeline/model_set.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "common/cli.h"
#include "common/dataset_flags.h"
#include "common/option_flags.h"
#include "common/plot.h"
#include "common/report.h"

namespace {

using namespace btrf;

const char* kUsage =
    "usage: btrf_evaluate --model MODEL --dataset DIR [--split FILE] [options]\n"
    "%s"
    "  --model MODEL          model file written by btrf_train (RGB-D or RGB, detected from the file); given\n"
    "                         more than once, one set of models (docs/tools.md, \"Several models\"): each frame\n"
    "                         is placed in the model that explains it, or none\n"
    "  --true-model N         with several --model: the index (from 0) of the one trained on this dataset's\n"
    "                         scene (default 0); a pose in another is counted as wrong_model, not in the figures\n"
    "  --sift-model FILE      an RGB model of the same scene whose SIFT forest joins an RGB-D model's\n"
    "                         correspondences (its keypoints with the query depth) in the same RANSAC\n"
    "  --sift-weight K        with --sift-model: each keypoint counts as K forest pixels in that RANSAC\n"
    "                         (default 1)\n"
    "  --max-leaves N         N_max of either model (default 16; 1 = no backtracking)\n"
    "  --pixels, --hypotheses, --inlier-threshold, --refine-thresholds, --dc-weight: short names of\n"
    "                         --num-pixels, --num-hypotheses (RGB: --rgb-num-hypotheses), --inlier-threshold-m,\n"
    "                         --refine-thresholds-m, --descriptor-dc-weight\n"
    "  --threads N            threads (default: all cores)\n"
    "  --sweep LIST           also evaluate these N_max values, e.g. 1,2,4,8,16,32\n"
    "  --csv FILE             per-frame results (for the --max-leaves run)\n"
    "  --candidates FILE      RGB-D with a map: every candidate pose the verifier weighed, per frame (source,\n"
    "                         share of the frame the map explains, error, given or not)\n"
    "  --poses FILE           estimated poses (for the --max-leaves run), one line per frame with a pose:\n"
    "                         name tx ty tz qx qy qz qw (world_from_camera, metres; TUM's order)\n"
    "  --json FILE            summary as one JSON object\n"
    "  --plots DIR            PNG plots: error_cdf.png, and accuracy_vs_nmax.png with --sweep\n"
    "  --quiet                no progress output\n"
    "An RGB model (btrf_train --mode rgb) reads no depth; flags of the RGB-D pipeline are errors with it\n"
    "(and the other way round). --reprojection-threshold, --max-distance: short names of\n"
    "--reprojection-threshold-px, --max-descriptor-distance.\n"
    "  --cambridge DIR        Cambridge Landmarks scene instead of --dataset (dataset_test.txt, colour only;\n"
    "                         needs --fx, cx and cy default to the image centre); --cambridge-split train|test\n"
    "Pipeline options (the ROS parameters of the same names; default in brackets):\n"
    "%s";

struct Run {
  int max_leaves = PredictionOptions{}.max_leaves;
  std::vector<FrameEvaluation> frames;
  EvaluationSummary summary;
  // Several --model: the accepted poses per model (before the wrong ones are taken out of the figures), those in
  // another model than --true-model, and each frame's model (-1: none).
  std::vector<std::string> model_names;
  std::vector<int> frames_per_model;
  int wrong_model = 0;
  std::vector<int> frame_model;
};

// With several models: the index of the one trained on the dataset's scene (-1: one model, nothing to check).
struct TrueModel {
  int index = -1;
  std::vector<std::string> names;
};

// make(max_leaves) gives the relocalizer of one run.
using RelocalizeFn = std::function<RelocalizationResult(const RgbdFrame&)>;

Run evaluate(const std::function<RelocalizeFn(int)>& make, const std::vector<RgbdFrame>& frames, int max_leaves,
             bool quiet, const TrueModel& truth = {}) {
  const RelocalizeFn relocalize = make(max_leaves);
  Run run;
  run.max_leaves = max_leaves;
  run.model_names = truth.names;
  run.frames_per_model.assign(truth.names.size(), 0);
  for (size_t i = 0; i < frames.size(); ++i) {
    RelocalizationResult r = relocalize(frames[i]);
    if (truth.index >= 0) {
      run.frame_model.push_back(r.success ? r.model : -1);
      if (r.success && r.model >= 0) ++run.frames_per_model[r.model];
      if (r.success && r.model != truth.index) {  // a pose in another room: not a pose of this scene's figures
        ++run.wrong_model;
        r.success = false;
        r.failure_reason = "placed in model " + r.model_name + ", not the true model " + truth.names[truth.index];
      }
    }
    run.frames.push_back(evaluateFrame(frames[i], r));
    if (!quiet && ::isatty(2) && (i + 1) % 10 == 0)
      std::fprintf(stderr, "\r  N_max=%d: %zu/%zu frames   ", max_leaves, i + 1, frames.size());
  }
  if (!quiet && ::isatty(2)) std::fprintf(stderr, "\r%40s\r", "");
  run.summary = summarize(run.frames);
  return run;
}

void printTable(const Run& run, const std::string& what) {
  std::printf("N_max=%d, %s, %d frames\n", run.max_leaves, what.c_str(), run.summary.frames);
  report::printSummaryRows(run.summary);
  if (run.model_names.empty()) return;
  std::printf("  wrong model              %4d  (poses accepted in another model than the true one; not counted above)\n",
              run.wrong_model);
  std::printf("  poses per model         ");
  for (size_t i = 0; i < run.model_names.size(); ++i)
    std::printf("%s %s %d", i ? "," : "", run.model_names[i].c_str(), run.frames_per_model[i]);
  std::printf("\n");
}

std::string jsonSummary(const Run& run) {
  std::string json = "{" + report::summaryJsonFields(run.summary, run.max_leaves);
  if (!run.model_names.empty()) {
    json += ", \"wrong_model\": " + std::to_string(run.wrong_model) + ", \"frames_per_model\": {";
    for (size_t i = 0; i < run.model_names.size(); ++i)
      json += (i ? ", \"" : "\"") + run.model_names[i] + "\": " + std::to_string(run.frames_per_model[i]);
    json += "}";
  }
  return json + "}";
}

void writeCsv(const std::string& path, const Run& run) {
  std::ofstream out(path);
  if (!out) throw Error("cannot write " + path);
  out << "frame,success,translation_cm,rotation_deg,inliers,inlier_ratio,ms_total,ms_prepare,ms_descriptor,"
         "ms_forest,ms_ransac,ms_refine,nees,nees_position,nees_rotation,ms_keypoint,keypoint_matches,from_keypoints,"
         "ms_map,map_points,map_refined,map_residual_mm,map_share,ms_verify,ms_sift,model,failure_reason\n";
  for (size_t k = 0; k < run.frames.size(); ++k) {
    const FrameEvaluation& f = run.frames[k];
    const std::string model =
        run.frame_model.empty() || run.frame_model[k] < 0 ? std::string() : run.model_names[run.frame_model[k]];
    out << f.name << ',' << (f.success ? 1 : 0) << ',' << f.translation_cm << ',' << f.rotation_deg << ',' << f.inliers
        << ',' << f.inlier_ratio << ',' << f.timings.total_ms << ',' << f.timings.prepare_ms << ','
        << f.timings.descriptor_ms << ',' << f.timings.forest_ms << ',' << f.timings.ransac_ms << ','
        << f.timings.refine_ms << ',' << f.nees.full << ',' << f.nees.position << ',' << f.nees.rotation << ','
        << f.timings.keypoint_ms << ',' << f.keypoint_matches << ',' << (f.from_keypoints ? 1 : 0) << ','
        << f.timings.map_ms << ',' << f.map_points << ',' << (f.map_refined ? 1 : 0) << ',' << f.map_residual_mm
        << ',' << f.map_share << ',' << f.timings.verify_ms << "," << f.timings.sift_ms << "," << model << ",\"" << f.failure_reason << "\"\n";
  }
  if (!out) throw Error("cannot write " + path);
}

// One row per candidate pose the verifier weighed (RGB-D models with a map): its source, the share of the frame the
// map explains at it, its error, and whether it was given.
void writeCandidates(const std::string& path, const Run& run) {
  std::ofstream out(path);
  if (!out) throw Error("cannot write " + path);
  out << "frame,source,map_share,fine_share,visibility,seen_through,inliers,inlier_ratio,translation_cm,rotation_deg,chosen\n";
  for (const FrameEvaluation& f : run.frames)
    for (const FrameEvaluation::Candidate& c : f.candidates)
      out << f.name << ',' << c.pose.source << ',' << c.pose.map_share << ',' << c.pose.fine_share << ','
          << c.pose.visibility << ','
          << c.pose.seen_through << ',' << c.pose.inliers << ','
          << c.pose.inlier_ratio << ',' << c.translation_cm << ',' << c.rotation_deg << ',' << (c.pose.chosen ? 1 : 0)
          << '\n';
  if (!out) throw Error("cannot write " + path);
}

void writePoses(const std::string& path, const Run& run) {
  std::ofstream out(path);
  if (!out) throw Error("cannot write " + path);
  out << "# name tx ty tz qx qy qz qw (world_from_camera, metres)\n";
  out.precision(9);
  for (const FrameEvaluation& f : run.frames) {
    if (!f.success) continue;
    const Eigen::Vector3d t = f.world_from_camera.translation();
    const Eigen::Quaterniond q(f.world_from_camera.rotation());
    out << f.name << ' ' << t.x() << ' ' << t.y() << ' ' << t.z() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z()
        << ' ' << q.w() << '\n';
  }
  if (!out) throw Error("cannot write " + path);
}

void writePlots(const std::string& dir, const Run& main_run, const std::vector<Run>& sweep) {
  std::vector<double> t, r;
  for (const FrameEvaluation& f : main_run.frames) {
    t.push_back(f.translation_cm);
    r.push_back(f.rotation_deg);
  }
  plot::Axes cdf{"Cumulative error distribution (N_max=" + std::to_string(main_run.max_leaves) + ")",
                 "error threshold (cm for translation, degrees for rotation)",
                 "% of frames",
                 0,
                 10,
                 0,
                 100};
  plot::writeLinePlot(dir + "/error_cdf.png", cdf,
                      {plot::cumulative("translation (cm)", t, 10, {200, 80, 20}),
                       plot::cumulative("rotation (deg)", r, 10, {30, 30, 220})});
  if (sweep.empty()) return;
  plot::Series s5{"5 cm / 5 deg", {}, {}, {200, 80, 20}, true}, s2{"2 cm / 2 deg", {}, {}, {30, 30, 220}, true};
  double lo = 100;
  for (const Run& run : sweep) {
    s5.x.push_back(run.max_leaves);
    s5.y.push_back(run.summary.pct_5cm_5deg);
    s2.x.push_back(run.max_leaves);
    s2.y.push_back(run.summary.pct_2cm_2deg);
    lo = std::min(lo, run.summary.pct_2cm_2deg);
  }
  plot::Axes acc{"Accuracy against N_max (backtracking leaves)",
                 "N_max",
                 "% of frames",
                 double(sweep.front().max_leaves),
                 double(sweep.back().max_leaves),
                 std::max(0.0, std::floor(lo / 10) * 10 - 10),
                 100,
                 true};
  if (acc.x_max <= acc.x_min) acc.x_max = acc.x_min * 2;
  plot::writeLinePlot(dir + "/accuracy_vs_nmax.png", acc, {s5, s2});
}

// The frames to evaluate: --dataset DIR (any format openDataset reads) or --cambridge DIR; an RGB model reads no
// depth.
std::vector<RgbdFrame> loadFrames(const cli::Flags& flags, const Relocalizer& model, std::string* dir,
                                  Dataset* dataset) {
  const bool rgb = model.kind() == ModelKind::kRgb;
  if (flags.has("cambridge")) {  // Cambridge Landmarks: --dataset DIR --format cambridge --split dataset_S.txt
    if (flags.has("dataset")) throw Error("--cambridge and --dataset exclude each other");
    *dir = flags.required("cambridge");
    DatasetOptions o = cli::datasetOptions(flags);
    o.format = DatasetFormat::Cambridge;
    o.split_file = "dataset_" + flags.str("cambridge-split", "test") + ".txt";
    *dataset = openDataset(*dir, o);
  } else {
    *dir = flags.required("dataset");
    *dataset = cli::openDatasetForModel(*dir, flags, model.depthRegistration(), "btrf_evaluate");
  }
  if (rgb)  // RGB only at test time: the depth images are not even read
    for (FrameRecord& f : dataset->frames) f.depth_path.clear();
  std::vector<RgbdFrame> with_pose = loadFramesWithPose(*dataset);
  if (with_pose.empty()) throw Error(*dir + ": no frame with a ground-truth pose to evaluate");
  return with_pose;
}

void printSweep(const std::vector<Run>& sweep) {
  if (sweep.empty()) return;
  std::printf("\n  N_max   5cm/5deg   2cm/2deg  10cm/10deg  median cm  median deg  ms/frame\n");
  for (const Run& r : sweep)
    std::printf("  %5d   %7.1f %%  %7.1f %%  %8.1f %%  %9.2f  %10.2f  %8.1f\n", r.max_leaves, r.summary.pct_5cm_5deg,
                r.summary.pct_2cm_2deg, r.summary.pct_10cm_10deg, r.summary.median_translation_cm,
                r.summary.median_rotation_deg, r.summary.median_timings.total_ms);
}

void writeOutputs(const cli::Flags& flags, const Run& main_run, const std::vector<Run>& sweep) {
  if (flags.has("csv")) writeCsv(flags.str("csv"), main_run);
  if (flags.has("candidates")) writeCandidates(flags.str("candidates"), main_run);
  if (flags.has("poses")) writePoses(flags.str("poses"), main_run);
  if (flags.has("json")) {
    std::ofstream out(flags.str("json"));
    std::string json = jsonSummary(main_run);
    if (!sweep.empty()) {
      json.pop_back();
      json += ", \"sweep\": [";
      for (size_t i = 0; i < sweep.size(); ++i) json += (i ? ", " : "") + jsonSummary(sweep[i]);
      json += "]}";
    }
    out << json << "\n";
    if (!out) throw Error("cannot write " + flags.str("json"));
  }
  if (flags.has("plots")) {
    std::filesystem::create_directories(flags.str("plots"));
    writePlots(flags.str("plots"), main_run, sweep);
  }
}

// "5000 pixels" or "RGB only, 64-d SIFT, all keypoints": the configuration line of the table.
std::string describeRun(const Relocalizer& model, const PipelineOptions& options) {
  if (model.kind() == ModelKind::kRgbd) {
    std::string d = std::to_string(options.rgbd.num_pixels) + " pixels";
    const std::string m = model.describe();
    const size_t sift = m.find("with a SIFT forest of ");
    if (sift != std::string::npos) d += ", " + m.substr(sift, m.find(')', sift) + 1 - sift);
    return d;
  }
  return "RGB only, " + std::to_string(static_cast<const RgbRelocalizer&>(model).forest().dims()) + "-d SIFT, " +
         (options.rgb.max_keypoints > 0 ? std::to_string(options.rgb.max_keypoints) : std::string("all")) +
         " keypoints";
}

int run(int argc, char** argv) {
  std::set<std::string> known = cli::datasetFlagNames();
  for (const std::string& f : cli::optionFlagNames()) known.insert(f);
  for (const char* f : {"model", "true-model", "sift-model", "sift-weight", "sweep", "csv", "candidates", "poses", "json", "plots", "quiet", "help",
                        "cambridge", "cambridge-split"})
    known.insert(f);
  const cli::Flags flags(argc, argv, known, {"quiet", "help"});
  if (flags.has("help")) {
    std::printf(kUsage, cli::datasetFlagsHelp(), cli::optionFlagsHelp().c_str());
    return 0;
  }
  const bool quiet = flags.has("quiet");
  const std::string model_path = flags.required("model");
  const std::vector<std::string> model_paths = flags.all("model");
  if (flags.has("true-model") && model_paths.size() < 2) throw Error("--true-model needs --model given more than once");
  std::vector<int> sweep_values = flags.integers("sweep", {});
  for (int v : sweep_values)
    if (v < 1) throw Error("--sweep values must be >= 1");
  if (flags.has("sift-weight") && flags.str("sift-model").empty()) throw Error("--sift-weight needs --sift-model");
  // One relocalizer of either kind from the file, with the options table's defaults and the flags given.
  // Several --model: one set (pipeline/model_set.h, openModels: named by its file, placed by the placement file
  // beside it, else in the set's map frame as it is); --true-model says which one was trained on this dataset's
  // scene. The poses are compared with the dataset's ground truth as they come: offline, place none.
  TrueModel truth;
  std::shared_ptr<const Relocalizer> true_model;
  std::shared_ptr<const Relocalizer> model;
  if (model_paths.size() > 1) {
    if (flags.has("sift-model")) throw Error("--sift-model applies to one --model only");
    truth.index = flags.integer("true-model", 0);
    if (truth.index < 0 || truth.index >= static_cast<int>(model_paths.size()))
      throw Error("--true-model must be an index of the --model list, 0 to " + std::to_string(model_paths.size() - 1));
    model = openModels(model_paths, PipelineOptions{});
    const auto& set = static_cast<const ModelSet&>(*model);
    for (size_t i = 0; i < set.size(); ++i) truth.names.push_back(set.model(i).name);
    true_model = set.model(truth.index).relocalizer;
  } else {
    model = openRelocalizer(model_path, PipelineOptions{}, flags.str("sift-model"));
    true_model = model;
  }
  const bool rgb = model->kind() == ModelKind::kRgb;
  if (model->depthRegistration() && flags.has("sift-model") &&
      cli::registrationChoice(flags) == cli::RegistrationChoice::kAuto)
    std::fprintf(stderr,
                 "btrf_evaluate: note: the RGB-D model was trained on registered depth; the SIFT forest's keypoints "
                 "read the same registered depth, so its labels should too (btrf_train --mode rgb reads the depth "
                 "at the colour pixel unless given --register-depth TX,TY,TZ with the colour intrinsics)\n");
  PipelineOptions options;
  cli::applyOptionFlags(flags, model->kind(), &options);
  if (flags.has("sift-weight")) {
    options.rgbd.sift_weight = flags.integer("sift-weight", 1);
    options.rgbd.validate();
  }
  if (options.rgbd.threads > 0) omp_set_num_threads(options.rgbd.threads);
  const int max_leaves = rgb ? options.rgb.prediction.max_leaves : options.rgbd.prediction.max_leaves;
  const auto make = [model, options](int n_max) -> RelocalizeFn {
    PipelineOptions o = options;
    o.rgbd.prediction.max_leaves = n_max;
    o.rgb.prediction.max_leaves = n_max;
    o.rgbd.sift_prediction.max_leaves = n_max;  // --sift-model's forest too
    const std::shared_ptr<const Relocalizer> relocalizer = model->withOptions(o);
    return [relocalizer](const RgbdFrame& f) { return relocalizer->relocalize(f); };
  };
  std::string dir;
  Dataset dataset;
  // The frames as the true model reads them (its depth registration: the dataset's sensor).
  const std::vector<RgbdFrame> with_pose = loadFrames(flags, *true_model, &dir, &dataset);
  std::string models = model_path;
  if (truth.index >= 0) {
    models = std::to_string(model_paths.size()) + " models (";
    for (size_t i = 0; i < truth.names.size(); ++i)
      models += (i ? ", " : "") + truth.names[i] + (static_cast<int>(i) == truth.index ? " [true]" : "");
    models += ")";
  }
  std::printf("btrf_evaluate: %s (%s model) on %s (%s), %zu frames\n", models.c_str(), rgb ? "RGB" : "RGB-D",
              dir.c_str(), toString(dataset.format).c_str(), with_pose.size());
  const Run main_run = evaluate(make, with_pose, max_leaves, quiet, truth);
  printTable(main_run, describeRun(*model, options));
  std::vector<Run> sweep;
  for (int v : sweep_values)
    sweep.push_back(v == max_leaves ? main_run : evaluate(make, with_pose, v, quiet, truth));
  printSweep(sweep);
  writeOutputs(flags, main_run, sweep);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_evaluate", run, argc, argv);
}
