// btrf_benchmark: times every stage of RGB-D relocalization (warm-up, repetitions, median and spread; the forest
// split into greedy descent, timed at N_max = 1 on the same frames, and backtracking), with
// one thread and with all threads, next to the accuracy of the same runs; model loading, model size, depth
// conversion, optionally training; and a second configuration as a ratio against the first.
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <omp.h>
#include <opencv2/imgcodecs.hpp>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"
#include "btrf/pipeline/evaluation.h"
#include "btrf/forest/model_file.h"
#include "btrf/forest/trainer.h"
#include "btrf/geometry/depth.h"
#include "btrf/pipeline/model_loader.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "common/cli.h"
#include "common/dataset_flags.h"
#include "common/option_flags.h"

namespace {

using namespace btrf;
using Clock = std::chrono::steady_clock;

const char* kUsage =
    "usage: btrf_benchmark --model MODEL --dataset DIR [--split FILE] [options]\n"
    "%s"
    "  --frames N             test frames used, evenly spread over the split (default 20)\n"
    "  --repetitions R        timed repetitions per frame after one warm-up (default 5)\n"
    "  --threads LIST         thread counts to time (default 1,0; 0 = all cores)\n"
    "  --max-leaves N, --pixels N, --hypotheses K, --max-margin G: the configuration (any pipeline option below)\n"
    "  --compare-max-leaves N time a second configuration with this N_max and print ratios\n"
    "  --compare-max-margin G time a second configuration with this --max-margin and print ratios\n"
    "  --compare-model MODEL  time a second model with the same settings and print ratios\n"
    "  --train-split FILE     also time training a forest (model's options) on these frames, once\n"
    "Pipeline options (the ROS parameters of the same names; default in brackets; --threads is the list above):\n"
    "%s";


struct Spread {
  double median = 0, p25 = 0, p75 = 0;
};

Spread spread(std::vector<double> v) {
  Spread s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto at = [&](double q) { return v[static_cast<size_t>(q * (v.size() - 1) + 0.5)]; };
  s.median = btrf::median(v);
  s.p25 = at(0.25);
  s.p75 = at(0.75);
  return s;
}

// CPU time of the whole process (all threads), ms: what a stage costs whatever else runs on the machine. With
// one thread it is the work itself, and stays comparable between runs on a loaded machine; the wall times
// above it include the time the process waited for a core.
double processCpuMs() {
  timespec ts{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

struct StageSamples {
  std::vector<double> prepare, descriptor, forest, ransac, refine, total, cpu;
  std::vector<double> keypoint;  // the keypoint stage, of the runs where it ran (RGB-D models with a keypoint map)
  std::vector<double> map;       // the map refinement, of the runs where it ran (RGB-D models with a map)
  std::vector<double> verify;    // the verifier, of the runs where it ran (RGB-D models with a map)
  std::vector<double> sift;      // the SIFT forest's candidate, of the runs where it ran (a SIFT forest beside)
  std::vector<double> leaves_per_query;  // leaves examined per pixel and tree
  std::vector<double> descent;           // forest time of the same frame at N_max = 1: the greedy descent alone
  void add(const StageTimings& t) {
    prepare.push_back(t.prepare_ms);
    descriptor.push_back(t.descriptor_ms);
    forest.push_back(t.forest_ms);
    ransac.push_back(t.ransac_ms);
    refine.push_back(t.refine_ms);
    total.push_back(t.total_ms);
    if (t.keypoint_ms > 0.0) keypoint.push_back(t.keypoint_ms);
    if (t.map_ms > 0.001) map.push_back(t.map_ms);
    if (t.verify_ms > 0.0) verify.push_back(t.verify_ms);
    if (t.sift_ms > 0.0) sift.push_back(t.sift_ms);
  }
};

struct Measurement {
  std::string label;
  int threads = 0;
  StageSamples stages;
  EvaluationSummary accuracy;
};

Measurement measure(const std::string& label, const Relocalizer& model, const std::vector<RgbdFrame>& frames,
                    PipelineOptions options, int threads, int repetitions) {
  options.rgbd.threads = options.rgb.threads = threads;
  const std::shared_ptr<const Relocalizer> timed = model.withOptions(options);
  const Relocalizer& relocalizer = *timed;
  PipelineOptions descent_options = options;
  descent_options.rgbd.prediction.max_leaves = descent_options.rgb.prediction.max_leaves = 1;
  const std::shared_ptr<const Relocalizer> descent = model.withOptions(descent_options);
  Measurement m;
  m.label = label;
  m.threads = threads > 0 ? threads : omp_get_max_threads();
  std::vector<FrameEvaluation> evals;
  for (const RgbdFrame& f : frames) {
    evals.push_back(evaluateFrame(f, relocalizer.relocalize(f)));  // warm-up, and the accuracy
    for (int rep = 0; rep < repetitions; ++rep) {
      const double cpu0 = processCpuMs();
      const RelocalizationResult r = relocalizer.relocalize(f);
      m.stages.cpu.push_back(processCpuMs() - cpu0);
      m.stages.add(r.timings);
      m.stages.descent.push_back(descent->relocalize(f).timings.forest_ms);
      if (r.correspondences > 0)
        m.stages.leaves_per_query.push_back(static_cast<double>(r.leaves_examined) /
                                            (static_cast<double>(r.correspondences) * model.numTrees()));
    }
  }
  m.accuracy = summarize(evals);
  return m;
}

void printMeasurement(const Measurement& m) {
  auto row = [](const char* name, const std::vector<double>& v) {
    const Spread s = spread(v);
    std::printf("    %-28s %8.2f ms  (IQR %.2f-%.2f)\n", name, s.median, s.p25, s.p75);
  };
  std::printf("  %s, %d thread%s: %.1f %% within 5 cm / 5 deg, median %.2f cm %.2f deg\n", m.label.c_str(), m.threads,
              m.threads == 1 ? "" : "s", m.accuracy.pct_5cm_5deg, m.accuracy.median_translation_cm,
              m.accuracy.median_rotation_deg);
  row("pixel sampling + points", m.stages.prepare);
  row("descriptors (WHT)", m.stages.descriptor);
  row("forest (descent+backtrack)", m.stages.forest);
  row("  of which descent (N_max 1)", m.stages.descent);
  std::printf("    %-28s %8.2f ms\n", "  of which backtracking",
              spread(m.stages.forest).median - spread(m.stages.descent).median);
  row("preemptive RANSAC", m.stages.ransac);
  row("refinement", m.stages.refine);
  // A stage that runs on some frames only: its time where it ran, and on how many runs.
  const auto where = [&](const char* label, const std::vector<double>& samples) {
    if (samples.empty()) return;
    row(label, samples);
    std::printf("    %-28s %8zu of %zu runs\n", "  it ran in", samples.size(), m.stages.total.size());
  };
  where("keypoint stage, where it ran", m.stages.keypoint);
  where("map refinement, where it ran", m.stages.map);
  where("verifier, where it ran", m.stages.verify);
  where("SIFT forest, where it ran", m.stages.sift);
  row("end to end", m.stages.total);
  row("end to end, CPU time", m.stages.cpu);
  std::printf("    %-28s %8.2f\n", "leaves examined per tree", spread(m.stages.leaves_per_query).median);
}

std::vector<RgbdFrame> pickFrames(const Dataset& dataset, int count) {
  std::vector<RgbdFrame> all = loadFramesWithPose(dataset);
  if (all.empty()) throw Error("no frame with a ground-truth pose");
  std::vector<RgbdFrame> picked;
  const size_t n = std::min(all.size(), static_cast<size_t>(std::max(count, 1)));
  for (size_t k = 0; k < n; ++k) picked.push_back(all[k * all.size() / n]);
  return picked;
}

void timeLoading(const std::string& path, int repetitions) {
  std::vector<double> ms;
  for (int r = 0; r <= repetitions; ++r) {
    const auto t0 = Clock::now();
    const std::shared_ptr<const Relocalizer> m = openRelocalizer(path, PipelineOptions{});
    if (r > 0) ms.push_back(msSince(t0));  // the first load warms the page cache
  }
  const Spread s = spread(ms);
  std::printf("model %s: %.1f MB, load %.1f ms (IQR %.1f-%.1f)\n", path.c_str(), std::filesystem::file_size(path) / 1e6,
              s.median, s.p25, s.p75);
}

void timeDepthConversion(const Dataset& dataset, int repetitions) {
  const FrameRecord& rec = dataset.frames.front();
  if (rec.depth_path.empty()) return;
  const cv::Mat raw = cv::imread(rec.depth_path, cv::IMREAD_UNCHANGED);
  if (raw.empty()) return;
  std::vector<double> ms;
  for (int r = 0; r <= repetitions * 4; ++r) {
    const auto t0 = Clock::now();
    const cv::Mat d = depthToMetres(raw, rec.depth_scale_m);
    if (r > 0) ms.push_back(msSince(t0));
  }
  std::printf("depth conversion (%dx%d): %.2f ms median\n", raw.cols, raw.rows, spread(ms).median);
  if (!dataset.registration) return;
  const cv::Mat metres = depthToMetres(raw, rec.depth_scale_m);
  ms.clear();
  for (int r = 0; r <= repetitions * 4; ++r) {
    const auto t0 = Clock::now();
    const cv::Mat d = registerDepth(metres, *dataset.registration);
    if (r > 0) ms.push_back(msSince(t0));
  }
  std::printf("depth registration to colour (--register-depth, at loading): %.2f ms median\n", spread(ms).median);
}

// o: the options the benchmark's frames were opened with (registered when the model's training registered them); the
// estimate of the registration (btrf_train: 4-5 s on redkitchen) is not timed.
void timeTraining(const std::string& dir, const cli::Flags& flags, DatasetOptions o, const TrainingOptions& options) {
  o.split_file = flags.str("train-split");
  const std::vector<RgbdFrame> frames = loadFramesWithPose(openDataset(dir, o));
  TrainingSummary summary;
  trainForest(frames, options, {}, &summary);
  std::printf("training: %zu frames, %lld samples, %lld nodes: %.1f s on %d threads\n", frames.size(),
              static_cast<long long>(summary.samples), static_cast<long long>(summary.nodes), summary.seconds,
              omp_get_max_threads());
}

void printRatios(const Measurement& base, const Measurement& other) {
  const double a = spread(base.stages.total).median, b = spread(other.stages.total).median;
  std::printf(
      "  ratio %s / %s (%d threads): end to end %.2fx (CPU time %.2fx), forest %.2fx; 5 cm / 5 deg %.1f vs %.1f %%\n",
      other.label.c_str(), base.label.c_str(), base.threads, b / a,
      spread(other.stages.cpu).median / spread(base.stages.cpu).median,
      spread(other.stages.forest).median / spread(base.stages.forest).median, other.accuracy.pct_5cm_5deg,
      base.accuracy.pct_5cm_5deg);
}

// The second configuration of --compare-model, --compare-max-leaves or --compare-max-margin (empty label: none).
std::string otherConfiguration(const cli::Flags& flags, const PipelineOptions& options,
                               std::shared_ptr<const Relocalizer>* other_model, PipelineOptions* other_options) {
  std::string other_label;
  if (flags.has("compare-model")) {
    *other_model = openRelocalizer(flags.str("compare-model"), PipelineOptions{});
    other_label = "model " + flags.str("compare-model");
  } else if (flags.has("compare-max-leaves") || flags.has("compare-max-margin")) {
    const int n_max = flags.integer("compare-max-leaves", options.rgbd.prediction.max_leaves);
    other_options->rgbd.prediction.max_leaves = other_options->rgb.prediction.max_leaves = n_max;
    other_label = "N_max=" + std::to_string(n_max);
    if (flags.has("compare-max-margin")) {
      other_options->rgbd.prediction.max_margin = static_cast<float>(flags.number("compare-max-margin", 0.0));
      other_label += " max_margin=" + flags.str("compare-max-margin");
    }
    other_options->validate();
  }
  return other_label;
}

int run(int argc, char** argv) {
  std::set<std::string> known = cli::datasetFlagNames();
  for (const std::string& f : cli::optionFlagNames()) known.insert(f);
  for (const char* f : {"model", "frames", "repetitions", "compare-max-leaves", "compare-max-margin", "compare-model",
                        "train-split", "help"})
    known.insert(f);
  const cli::Flags flags(argc, argv, known, {"help"});
  if (flags.has("help")) {
    std::printf(kUsage, cli::datasetFlagsHelp(), cli::optionFlagsHelp().c_str());
    return 0;
  }
  const int repetitions = flags.integer("repetitions", 5);
  if (repetitions < 1) throw Error("--repetitions must be >= 1");
  const std::vector<int> thread_counts = flags.integers("threads", {1, 0});
  const std::string model_path = flags.required("model");
  const std::string dir = flags.required("dataset");
  timeLoading(model_path, repetitions);
  const std::shared_ptr<const Relocalizer> model = openRelocalizer(model_path, PipelineOptions{});
  PipelineOptions options;
  cli::applyOptionFlags(flags, model->kind(), &options, {"threads"});
  DatasetOptions dataset_options;
  const Dataset dataset =
      cli::openDatasetForModel(dir, flags, model->depthRegistration(), "btrf_benchmark", &dataset_options);
  timeDepthConversion(dataset, repetitions);
  const std::vector<RgbdFrame> frames = pickFrames(dataset, flags.integer("frames", 20));
  const bool rgb = model->kind() == ModelKind::kRgb;
  std::printf("%zu frames x %d repetitions (after one warm-up each), %s model, N_max=%d, %d pixels, %d hypotheses\n",
              frames.size(), repetitions, toString(model->kind()),
              rgb ? options.rgb.prediction.max_leaves : options.rgbd.prediction.max_leaves, options.rgbd.num_pixels,
              rgb ? options.rgb.ransac.num_hypotheses : options.rgbd.ransac.num_hypotheses);

  std::shared_ptr<const Relocalizer> other_model = model;
  PipelineOptions other_options = options;
  const std::string other_label = otherConfiguration(flags, options, &other_model, &other_options);
  for (int threads : thread_counts) {
    const Measurement base = measure("baseline", *model, frames, options, threads, repetitions);
    printMeasurement(base);
    if (other_label.empty()) continue;
    const Measurement other = measure(other_label, *other_model, frames, other_options, threads, repetitions);
    printMeasurement(other);
    printRatios(base, other);
  }
  if (flags.has("train-split")) {
    const auto* rgbd = dynamic_cast<const RgbdRelocalizer*>(model.get());
    if (!rgbd) throw Error("--train-split times RGB-D training: give an RGB-D model");
    timeTraining(dir, flags, dataset_options, rgbd->forest().trainingOptions());
  }
  struct rusage usage;
  ::getrusage(RUSAGE_SELF, &usage);
  std::printf("peak memory: %.0f MB\n", usage.ru_maxrss / 1024.0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return btrf::cli::guardedMain("btrf_benchmark", run, argc, argv);
}
