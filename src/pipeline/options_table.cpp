#include "btrf/pipeline/options_table.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "btrf/error.h"

namespace btrf {
namespace {

// A member of PipelineOptions as an OptionField (a captureless lambda converted to a function pointer).
#define BTRF_FIELD(T, member) OptionField(+[](PipelineOptions& o) -> T& { return o.member; })

constexpr double kBig = 1e9;
constexpr OptionType I = OptionType::kInt, U = OptionType::kUint, D = OptionType::kDouble, F = OptionType::kFloat,
                     L = OptionType::kDoubleList;
constexpr OptionScope RGBD = OptionScope::kRgbd, RGB = OptionScope::kRgb, BOTH = OptionScope::kBoth;
const OptionField kNone{};

std::vector<OptionSpec> rgbdRows() {
  return {
      {"num_pixels", I, RGBD, false, 3, kBig, "pixels", "query pixels with valid depth per frame",
       BTRF_FIELD(int, rgbd.num_pixels), kNone},
      {"max_leaves", I, RGBD, true, 1, 256, "leaves",
       "N_max, leaves examined per tree at most (1: plain descent, no backtracking)",
       BTRF_FIELD(int, rgbd.prediction.max_leaves), kNone},
      {"max_margin", F, RGBD, true, 0, 1000, "grey levels",
       "adaptive backtracking: stop when the next branch lies farther from its threshold (above 510, e.g. 1000: "
       "fixed N_max, the paper)",
       BTRF_FIELD(float, rgbd.prediction.max_margin), kNone},
      {"descriptor_dc_weight", F, RGBD, true, 0, 100, "",
       "weight of the patch mean intensities in the leaf descriptor distance",
       BTRF_FIELD(float, rgbd.prediction.descriptor_dc_weight), kNone},
      {"num_hypotheses", I, RGBD, true, 1, 65536, "", "K, preemptive RANSAC hypotheses",
       BTRF_FIELD(int, rgbd.ransac.num_hypotheses), kNone},
      {"batch_size", I, RGBD, true, 1, 100000, "correspondences", "added to the score per preemptive round",
       BTRF_FIELD(int, rgbd.ransac.batch_size), kNone},
      {"max_attempts_factor", I, RGBD, false, 1, kBig, "", "at most K times this many minimal samples",
       BTRF_FIELD(int, rgbd.ransac.max_attempts_factor), kNone},
      {"refine_iterations", I, RGBD, true, 0, 100, "",
       "final refinement: re-collect inliers and refit at most this often",
       BTRF_FIELD(int, rgbd.ransac.refine_iterations), kNone},
      {"ransac_seed", U, RGBD, false, 0, kBig, "", "RANSAC seed (the same frame gives the same pose)",
       BTRF_FIELD(uint64_t, rgbd.ransac.seed), kNone},
      {"inlier_threshold_m", D, RGBD, true, 0.001, 10, "m", "a correspondence within this 3-D distance is an inlier",
       BTRF_FIELD(double, rgbd.kabsch.inlier_threshold_m), kNone},
      {"rigidity_tolerance_m", D, RGBD, true, 0.001, 10, "m",
       "allowed difference of pairwise distances in a minimal sample",
       BTRF_FIELD(double, rgbd.kabsch.rigidity_tolerance_m), kNone},
      {"min_sample_spread_m", D, RGBD, false, 0, kBig, "m", "sampled camera points closer than this are degenerate",
       BTRF_FIELD(double, rgbd.kabsch.min_sample_spread_m), kNone},
      {"refine_thresholds_m", L, RGBD, false, 0, kBig, "m",
       "extra refinement stages on the inliers within each tighter threshold in turn",
       BTRF_FIELD(std::vector<double>, rgbd.refine_thresholds_m), kNone},
      {"refine_below_inlier_ratio", D, RGBD, false, 0, 1.01, "",
       "the refine_thresholds_m stages run only when RANSAC's inlier ratio is below this (1: always)",
       BTRF_FIELD(double, rgbd.refine_below_inlier_ratio), kNone},
      {"min_inliers", I, RGBD, true, 3, 100000, "", "fewer final inliers is a failure",
       BTRF_FIELD(int, rgbd.min_inliers), kNone},
      {"min_inlier_ratio", D, RGBD, true, 0, 1, "",
       "lower inliers / correspondences is a failure (correct poses: at least 30 % on redkitchen, 12 % on the "
       "synthetic fixture; its wrong pose 4.4 %)",
       BTRF_FIELD(double, rgbd.min_inlier_ratio), kNone},
      {"min_inlier_ratio_cv_factor", D, RGBD, true, 0, 1, "",
       "and lower than this times the model's cross-validated inlier ratio (5th percentile of its correct held-out "
       "poses; btrf_train prints it) is a failure; 0: off",
       BTRF_FIELD(double, rgbd.min_inlier_ratio_cv_factor), kNone},
      {"keypoint_stage", I, RGBD, true, 0, 1, "",
       "models with a keypoint map: 1, the keypoint stage runs when the forest gives no pose (see "
       "keypoint_below_inlier_ratio); 0: never",
       BTRF_FIELD(int, rgbd.keypoints.enabled), kNone},
      {"keypoint_below_inlier_ratio", D, RGBD, false, 0, 1.01, "",
       "and also after a forest pose with an inlier ratio below this (0: only when the forest gives no pose)",
       BTRF_FIELD(double, rgbd.keypoints.below_inlier_ratio), kNone},
      {"keypoint_ratio", F, RGBD, false, 0.01, 1, "",
       "keypoint stage: best / second best descriptor distance (a distinct map point)",
       BTRF_FIELD(float, rgbd.keypoints.ratio), kNone},
      {"keypoint_inlier_threshold_m", D, RGBD, false, 0.001, 10, "m",
       "keypoint stage: a matched keypoint within this 3-D distance is an inlier",
       BTRF_FIELD(double, rgbd.keypoints.inlier_threshold_m), kNone},
      {"keypoint_min_inliers", I, RGBD, true, 3, 100000, "",
       "keypoint stage: its pose replaces the forest's outcome with at least this many inliers",
       BTRF_FIELD(int, rgbd.keypoints.min_inliers), kNone},
      {"map_refinement", I, RGBD, true, 0, 1, "",
       "models with a map beside them (MODEL.map.pcd): 1, poses are refined against the map's surfaces "
       "(point-to-plane, the pose as a prior): with the verifier those it lets through "
       "(verifier_refine_above_fine_share), without it every accepted pose; 0: never",
       BTRF_FIELD(int, rgbd.map_refinement.enabled), kNone},
      {"map_refinement_prior_weight", D, RGBD, false, 0, 1e6, "",
       "map refinement: the pose's weight against the map (times its Gauss-Newton information); 0: the map alone",
       BTRF_FIELD(double, rgbd.map_refinement.prior_weight), kNone},
      {"map_refinement_max_residual_m", D, RGBD, false, 0, 1, "m",
       "map refinement: dropped when the matched points' RMS distance to the map's surfaces exceeds this (the map "
       "does not explain the view); 0: never",
       BTRF_FIELD(double, rgbd.map_refinement.max_residual_m), kNone},
      {"map_refinement_covariance_scale", D, RGBD, false, 1e-3, 1e3, "",
       "map refinement: a refined pose's covariance is the forest's calibrated one times this",
       BTRF_FIELD(double, rgbd.map_refinement.covariance_scale), kNone},
      {"map_refinement_pixel_stride", I, RGBD, false, 1, 64, "px",
       "map refinement: every stride-th query depth pixel in u and v",
       BTRF_FIELD(int, rgbd.map_refinement.pixel_stride), kNone},
      {"map_refinement_iterations", I, RGBD, false, 1, 100, "",
       "map refinement: Gauss-Newton steps at most (the map's nearest points found again at each)",
       BTRF_FIELD(int, rgbd.map_refinement.iterations), kNone},
      {"map_refinement_correspondence_sigma_m", D, RGBD, false, 0, 10, "m",
       "map refinement: the pose's inlier correspondences join the objective with this noise (0: the map alone)",
       BTRF_FIELD(double, rgbd.map_refinement.correspondence_sigma_m), kNone},
      {"verifier", I, RGBD, false, 0, 1, "",
       "models with a map: 1, every candidate pose (forest, keypoint stage, each refined) is scored by the share of "
       "the frame the map explains at it; the best is given or the frame refused; 0: the inlier bars alone",
       BTRF_FIELD(int, rgbd.verifier.enabled), kNone},
      {"verifier_min_share", D, RGBD, false, 0, 1, "",
       "verifier: a best pose at which the map explains less of the frame's depth is refused",
       BTRF_FIELD(double, rgbd.verifier.min_share), kNone},
      {"verifier_weak_share", D, RGBD, false, 0, 1.01, "",
       "verifier: a best pose the map explains less than this of needs verifier_weak_inlier_ratio",
       BTRF_FIELD(double, rgbd.verifier.weak_share), kNone},
      {"verifier_weak_inlier_ratio", D, RGBD, false, 0, 1, "",
       "verifier: the inlier ratio a weakly explained pose needs (see verifier_weak_share)",
       BTRF_FIELD(double, rgbd.verifier.weak_inlier_ratio), kNone},
      {"verifier_inlier_m", D, RGBD, false, 1e-4, 1, "m",
       "verifier: a depth point within this of the map's surface (normals agreeing) is explained",
       BTRF_FIELD(double, rgbd.verifier.inlier_m), kNone},
      {"verifier_min_normal_cos", D, RGBD, false, 0, 1, "",
       "verifier: |cos| of the angle between a point's normal and the map's at least this",
       BTRF_FIELD(double, rgbd.verifier.min_normal_cos), kNone},
      {"verifier_pixel_stride", I, RGBD, false, 1, 64, "px", "verifier: every stride-th depth pixel in u and v",
       BTRF_FIELD(int, rgbd.verifier.pixel_stride), kNone},
      {"verifier_disagree_m", D, RGBD, false, 1e-3, 100, "m",
       "verifier: candidates farther apart disagree (see verifier_disagree_share)",
       BTRF_FIELD(double, rgbd.verifier.disagree_m), kNone},
      {"verifier_disagree_deg", D, RGBD, false, 1e-3, 180, "deg", "verifier: or turned more than this",
       BTRF_FIELD(double, rgbd.verifier.disagree_deg), kNone},
      {"verifier_disagree_share", D, RGBD, false, 0, 1, "",
       "verifier: a candidate that disagrees with the best and explains this share of what it explains leaves the "
       "frame without a pose",
       BTRF_FIELD(double, rgbd.verifier.disagree_share), kNone},
      {"verifier_fine_m", D, RGBD, false, 1e-4, 1, "m",
       "verifier: the finer bar (the share within it decides between a refined pose and its unrefined one)",
       BTRF_FIELD(double, rgbd.verifier.fine_m), kNone},
      {"verifier_refine_margin", D, RGBD, false, -1, 1, "",
       "verifier: a refined pose is kept where its share within verifier_fine_m is at least the unrefined one's + "
       "this (-1: always)",
       BTRF_FIELD(double, rgbd.verifier.refine_margin), kNone},
      {"verifier_refine_above_fine_share", D, RGBD, false, 0, 1.01, "",
       "verifier: only a pose whose share within verifier_fine_m is at least this is refined against the map (0: "
       "every pose; above 1: none)",
       BTRF_FIELD(double, rgbd.verifier.refine_above_fine_share), kNone},
      {"verifier_keypoints_below_share", D, RGBD, false, 0, 1.01, "",
       "verifier: the keypoint stage also runs when the forest's pose explains less than this of the frame",
       BTRF_FIELD(double, rgbd.verifier.keypoints_below_share), kNone},
      {"verifier_sift_below_share", D, RGBD, false, 0, 1.01, "",
       "verifier: the SIFT forest's candidate (a model with one) runs when the forest's pose explains less than this "
       "of the frame, or there is none",
       BTRF_FIELD(double, rgbd.verifier.sift_below_share), kNone},
      {"sift_candidate", I, RGBD, false, 0, 2, "",
       "with the verifier, the SIFT forest (a model with one) gives a candidate pose of its own: 1, Kabsch on its "
       "keypoints with depth; 2, PnP (the RGB-only pipeline); 0: its correspondences join the forest's RANSAC",
       BTRF_FIELD(int, rgbd.sift_candidate), kNone},
      {"verifier_covariance_share", D, RGBD, false, 0, 1, "",
       "verifier: below this share the pose's covariance grows by (this / share)^2; 0: never",
       BTRF_FIELD(double, rgbd.verifier.covariance_share), kNone},
      {"seed", U, RGBD, false, 0, kBig, "", "pixel sampling seed", BTRF_FIELD(uint64_t, rgbd.seed), kNone},
  };
}

// threads (both pipelines), then the RGB-only pipeline's own rows.
std::vector<OptionSpec> rgbRows() {
  return {
      {"threads", I, BOTH, false, 0, 1024, "",
       "threads for prediction, RANSAC and the map refinement (RGB: SIFT and prediction); 0: all",
       BTRF_FIELD(int, rgbd.threads), BTRF_FIELD(int, rgb.threads)},
      // ---- RGB-only pipeline
      {"rgb_max_leaves", I, RGB, true, 1, 256, "leaves", "RGB model: N_max, leaves examined per tree at most", kNone,
       BTRF_FIELD(int, rgb.prediction.max_leaves)},
      {"max_descriptor_distance", F, RGB, true, 0.01, 10, "",
       "RGB model: predictions whose nearest leaf descriptor is farther are dropped", kNone,
       BTRF_FIELD(float, rgb.prediction.max_descriptor_distance)},
      {"max_keypoints", I, RGB, false, 0, kBig, "keypoints",
       "RGB model: strongest query keypoints; 0: the model's SIFT setting", kNone, BTRF_FIELD(int, rgb.max_keypoints)},
      {"rgb_num_hypotheses", I, RGB, true, 1, 65536, "", "RGB model: preemptive RANSAC hypotheses", kNone,
       BTRF_FIELD(int, rgb.ransac.num_hypotheses)},
      {"rgb_batch_size", I, RGB, true, 1, 100000, "correspondences", "RGB model: added to the score per round", kNone,
       BTRF_FIELD(int, rgb.ransac.batch_size)},
      {"rgb_max_attempts_factor", I, RGB, false, 1, kBig, "", "RGB model: at most K times this many minimal samples",
       kNone, BTRF_FIELD(int, rgb.ransac.max_attempts_factor)},
      {"rgb_refine_iterations", I, RGB, true, 0, 100, "", "RGB model: final refinement rounds in RANSAC", kNone,
       BTRF_FIELD(int, rgb.ransac.refine_iterations)},
      {"rgb_ransac_seed", U, RGB, false, 0, kBig, "", "RGB model: RANSAC seed", kNone,
       BTRF_FIELD(uint64_t, rgb.ransac.seed)},
      {"reprojection_threshold_px", D, RGB, true, 0.1, 1000, "px", "RGB model: PnP RANSAC inlier threshold", kNone,
       BTRF_FIELD(double, rgb.pnp.reprojection_threshold_px)},
      {"min_sample_spread_px", D, RGB, false, 0, kBig, "px",
       "RGB model: sampled keypoints closer than this in the image are degenerate", kNone,
       BTRF_FIELD(double, rgb.pnp.min_sample_spread_px)},
      {"refine_max_iterations", I, RGB, false, 1, 1000, "", "RGB model: Levenberg-Marquardt iterations per refit",
       kNone, BTRF_FIELD(int, rgb.pnp.refine_max_iterations)},
      {"max_refit_points", I, RGB, false, 0, kBig, "points", "RGB model: inliers a refit uses at most; 0: all", kNone,
       BTRF_FIELD(int, rgb.pnp.max_refit_points)},
      {"rgb_min_inliers", I, RGB, true, 4, 100000, "", "RGB model: fewer final inliers is a failure", kNone,
       BTRF_FIELD(int, rgb.min_inliers)},
      {"rgb_min_inliers_cv_factor", D, RGB, true, 0, 1, "",
       "RGB model: and fewer than this times the model's cross-validated inlier count (5th percentile of its correct "
       "held-out poses; btrf_train prints it) is a failure; 0: off",
       kNone, BTRF_FIELD(double, rgb.min_inliers_cv_factor)},
      {"guided_radius_px", D, RGB, false, 0, 1000, "px",
       "RGB model: guided stage, map points matched within this radius of a keypoint at the first pose (0: off; "
       "models of format 2 and older have no map)",
       kNone, BTRF_FIELD(double, rgb.guided.radius_px)},
      {"guided_ratio", F, RGB, false, 0.01, 1, "", "RGB model: guided stage, best / second best descriptor distance",
       kNone, BTRF_FIELD(float, rgb.guided.ratio)},
      {"rgb_min_inlier_ratio", D, RGB, true, 0, 1, "", "RGB model: lower inliers / correspondences is a failure", kNone,
       BTRF_FIELD(double, rgb.min_inlier_ratio)},
      {"ransac_threads", I, RGB, false, 0, 1024, "",
       "RGB model: RANSAC threads (1: no OpenMP barriers, faster on busy cores); 0: all", kNone,
       BTRF_FIELD(int, rgb.ransac_threads)},
  };
}

#undef BTRF_FIELD

const OptionField& primary(const OptionSpec& spec) {
  return std::holds_alternative<std::monostate>(spec.rgbd) ? spec.rgb : spec.rgbd;
}

template <typename T>
T& member(const OptionField& field, PipelineOptions& options) {
  return std::get<T& (*)(PipelineOptions&)>(field)(options);
}

template <typename T>
void assign(const OptionSpec& spec, const T& value, PipelineOptions* options) {
  for (const OptionField* f : {&spec.rgbd, &spec.rgb})
    if (!std::holds_alternative<std::monostate>(*f)) member<T>(*f, *options) = value;
}

}  // namespace

bool OptionSpec::appliesTo(ModelKind kind) const {
  return scope == OptionScope::kBoth || (kind == ModelKind::kRgbd) == (scope == OptionScope::kRgbd);
}

std::string OptionSpec::flag() const {
  std::string f = std::string("--") + name;
  for (char& c : f)
    if (c == '_') c = '-';
  return f;
}

const char* OptionSpec::typeName() const {
  switch (type) {
    case OptionType::kInt:
    case OptionType::kUint:
      return "int";
    case OptionType::kDoubleList:
      return "double[]";
    default:
      return "double";
  }
}

const std::vector<OptionSpec>& optionsTable() {
  static const std::vector<OptionSpec> table = [] {
    std::vector<OptionSpec> t = rgbdRows();
    for (OptionSpec& s : rgbRows()) t.push_back(s);
    return t;
  }();
  return table;
}

const OptionSpec* findOption(const std::string& name) {
  for (const OptionSpec& s : optionsTable())
    if (name == s.name) return &s;
  return nullptr;
}

double numericValue(const OptionSpec& spec, const PipelineOptions& options) {
  PipelineOptions& o = const_cast<PipelineOptions&>(options);  // read only: the fields are reached by reference
  switch (spec.type) {
    case OptionType::kInt:
      return member<int>(primary(spec), o);
    case OptionType::kUint:
      return static_cast<double>(member<uint64_t>(primary(spec), o));
    case OptionType::kDouble:
      return member<double>(primary(spec), o);
    case OptionType::kFloat:
      return member<float>(primary(spec), o);
    default:
      throw Error(std::string(spec.name) + " is a list, not a number");
  }
}

void setNumeric(const OptionSpec& spec, double value, PipelineOptions* options) {
  const bool integral = spec.type == OptionType::kInt || spec.type == OptionType::kUint;
  if (!std::isfinite(value)) throw Error(std::string(spec.name) + " must be a finite number");
  if (integral && value != std::floor(value)) throw Error(std::string(spec.name) + " must be an integer");
  if (spec.type == OptionType::kInt && std::fabs(value) > std::numeric_limits<int>::max())
    throw Error(std::string(spec.name) + " is out of range");
  if (spec.type == OptionType::kUint && value < 0) throw Error(std::string(spec.name) + " must be >= 0");
  switch (spec.type) {
    case OptionType::kInt:
      return assign<int>(spec, static_cast<int>(value), options);
    case OptionType::kUint:
      return assign<uint64_t>(spec, static_cast<uint64_t>(value), options);
    case OptionType::kDouble:
      return assign<double>(spec, value, options);
    case OptionType::kFloat:
      return assign<float>(spec, static_cast<float>(value), options);
    default:
      throw Error(std::string(spec.name) + " is a list, not a number");
  }
}

std::vector<double> listValue(const OptionSpec& spec, const PipelineOptions& options) {
  if (spec.type != OptionType::kDoubleList) throw Error(std::string(spec.name) + " is not a list");
  return member<std::vector<double>>(primary(spec), const_cast<PipelineOptions&>(options));
}

void setList(const OptionSpec& spec, const std::vector<double>& value, PipelineOptions* options) {
  if (spec.type != OptionType::kDoubleList) throw Error(std::string(spec.name) + " is not a list");
  assign<std::vector<double>>(spec, value, options);
}

std::string formatValue(const OptionSpec& spec, const PipelineOptions& options) {
  std::ostringstream s;
  if (spec.type == OptionType::kDoubleList) {
    const std::vector<double> v = listValue(spec, options);
    s << "[";
    for (size_t i = 0; i < v.size(); ++i) s << (i ? ", " : "") << v[i];
    s << "]";
  } else {
    s << numericValue(spec, options);
  }
  return s.str();
}

bool sameOptions(const PipelineOptions& a, const PipelineOptions& b, bool runtime_only) {
  for (const OptionSpec& s : optionsTable()) {
    if (runtime_only && !s.runtime) continue;
    const bool same = s.type == OptionType::kDoubleList ? listValue(s, a) == listValue(s, b)
                                                        : numericValue(s, a) == numericValue(s, b);
    if (!same) return false;
  }
  return true;
}

std::string describeOptions(const PipelineOptions& options, ModelKind kind) {
  std::string out;
  for (const OptionSpec& s : optionsTable()) {
    if (!s.appliesTo(kind)) continue;
    out += (out.empty() ? "" : ", ") + std::string(s.name) + " " + formatValue(s, options);
  }
  return out;
}

}  // namespace btrf
