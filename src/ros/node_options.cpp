#include "btrf/ros/node_options.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <set>
#include <sstream>
#include <variant>
#include <vector>

#include <Eigen/Geometry>
#include <dynamic_reconfigure/Config.h>

#include "btrf/error.h"
#include "btrf/pipeline/options_table.h"

namespace btrf {
namespace ros {
namespace {

std::string describe(const XmlRpc::XmlRpcValue& v) {
  // toXml() would do, but this reads better in a log line.
  switch (v.getType()) {
    case XmlRpc::XmlRpcValue::TypeBoolean:
      return "a boolean";
    case XmlRpc::XmlRpcValue::TypeInt:
      return "an integer";
    case XmlRpc::XmlRpcValue::TypeDouble:
      return "a number";
    case XmlRpc::XmlRpcValue::TypeString:
      return "a string";
    case XmlRpc::XmlRpcValue::TypeArray:
      return "a list";
    case XmlRpc::XmlRpcValue::TypeStruct:
      return "a dictionary";
    default:
      return "an unsupported value";
  }
}

// Reads ~name into *value when present; throws naming the parameter when it has the wrong type. Integers
// are accepted where a double is wanted.
class Reader {
 public:
  explicit Reader(const ::ros::NodeHandle& nh) : nh_(nh) {}

  template <typename T>
  void read(const std::string& name, T* value, const std::function<void()>& check) {
    known_.insert(name);
    if (!nh_.hasParam(name)) return;
    XmlRpc::XmlRpcValue raw;
    nh_.getParam(name, raw);
    if (!get(raw, value)) throw Error("~" + name + ": expected " + expected(*value) + ", got " + describe(raw));
    try {
      check();
    } catch (const std::exception& e) {
      throw Error("~" + name + ": " + e.what());
    }
  }

 private:
  static bool get(XmlRpc::XmlRpcValue& v, bool* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeBoolean) return false;
    *out = static_cast<bool>(v);
    return true;
  }
  static bool get(XmlRpc::XmlRpcValue& v, int* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeInt) return false;
    *out = static_cast<int>(v);
    return true;
  }
  static bool get(XmlRpc::XmlRpcValue& v, uint64_t* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeInt || static_cast<int>(v) < 0) return false;
    *out = static_cast<uint64_t>(static_cast<int>(v));
    return true;
  }
  static bool get(XmlRpc::XmlRpcValue& v, double* out) {
    if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) {
      *out = static_cast<int>(v);
      return true;
    }
    if (v.getType() != XmlRpc::XmlRpcValue::TypeDouble) return false;
    *out = static_cast<double>(v);
    return true;
  }
  static bool get(XmlRpc::XmlRpcValue& v, float* out) {
    double d = 0.0;
    if (!get(v, &d)) return false;
    *out = static_cast<float>(d);
    return true;
  }
  static bool get(XmlRpc::XmlRpcValue& v, std::string* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeString) return false;
    *out = static_cast<std::string>(v);
    return true;
  }
  static bool get(XmlRpc::XmlRpcValue& v, std::vector<double>* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeArray) return false;
    std::vector<double> values;
    for (int i = 0; i < v.size(); ++i) {
      double d = 0.0;
      if (!get(v[i], &d)) return false;
      values.push_back(d);
    }
    *out = values;
    return true;
  }
  static std::string expected(bool) { return "a boolean"; }
  static std::string expected(int) { return "an integer"; }
  static std::string expected(uint64_t) { return "a non-negative integer"; }
  static std::string expected(double) { return "a number"; }
  static std::string expected(float) { return "a number"; }
  static std::string expected(const std::string&) { return "a string"; }
  static std::string expected(const std::vector<double>&) { return "a list of numbers"; }

  const ::ros::NodeHandle& nh_;

 public:
  // Private parameters (first level) that no read() asked for.
  std::vector<std::string> unknown() const {
    // Read by image_transport and diagnostic_updater through the same handle.
    std::set<std::string> others = {"image_transport", "depth_image_transport", "diagnostic_period"};
    std::vector<std::string> names, out;
    nh_.getParamNames(names);
    const std::string prefix = nh_.getNamespace() + "/";
    std::set<std::string> seen;
    for (const std::string& full : names) {
      if (full.compare(0, prefix.size(), prefix) != 0) continue;
      const std::string name = full.substr(prefix.size(), full.find('/', prefix.size()) - prefix.size());
      if (!known_.count(name) && !others.count(name) && seen.insert(name).second) out.push_back(name);
    }
    return out;
  }

 private:
  std::set<std::string> known_;
};

void requirePositive(double v, const char* what) {
  if (!(v > 0.0) || !std::isfinite(v)) throw Error(std::string(what) + " must be positive");
}
void requireNonNegative(double v, const char* what) {
  if (!(v >= 0.0) || !std::isfinite(v)) throw Error(std::string(what) + " must be >= 0");
}

// Every row of the options table, validating the whole after each: the defaults are valid, so a throw names
// this parameter.
void readPipeline(Reader& r, PipelineOptions* o) {
  const std::function<void()> check = [o] { o->validate(); };
  for (const OptionSpec& spec : optionsTable()) {
    if (spec.type == OptionType::kDoubleList) {
      std::vector<double> v = listValue(spec, *o);
      r.read(spec.name, &v, [&] {
        setList(spec, v, o);
        check();
      });
    } else {
      double v = numericValue(spec, *o);
      r.read(spec.name, &v, [&] {
        setNumeric(spec, v, o);
        check();
      });
    }
  }
}

// The cfg's numeric knobs, by name, through a dynamic_reconfigure message.
template <typename Visit>
void forEachKnob(dynamic_reconfigure::Config* msg, const Visit& visit) {
  for (auto& p : msg->ints) {
    double v = p.value;
    visit(p.name, &v);
    p.value = static_cast<int>(v);
  }
  for (auto& p : msg->doubles) visit(p.name, &p.value);
}

}  // namespace

Pose NodeOptions::mapFromModel() const {
  const std::vector<double>& v = map_from_model;
  Pose p = Pose::Identity();
  p.linear() = Eigen::Quaterniond(v[6], v[3], v[4], v[5]).normalized().toRotationMatrix();
  p.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return p;
}

const char* modeName(Mode mode) {
  return mode == Mode::kContinuous ? "continuous" : "on_demand";
}

void NodeOptions::validate() const {
  requireNonNegative(max_rate_hz, "max_rate_hz");
  if (queue_size < 1) throw Error("queue_size must be >= 1");
  requireNonNegative(max_sync_interval, "max_sync_interval");
  if (map_frame.empty()) throw Error("map_frame must not be empty");
  if (map_frame == odom_frame) throw Error("odom_frame must differ from map_frame");
  if (!base_frame.empty() && (base_frame == map_frame || base_frame == odom_frame))
    throw Error("base_frame must differ from map_frame and odom_frame");
  if (map_from_model.size() != 7) throw Error("map_from_model must be 7 numbers: x y z qx qy qz qw");
  for (double v : map_from_model)
    if (!std::isfinite(v)) throw Error("map_from_model must be finite");
  if (Eigen::Vector4d(map_from_model[3], map_from_model[4], map_from_model[5], map_from_model[6]).norm() < 1e-6)
    throw Error("map_from_model: the quaternion qx qy qz qw must not be zero");
  requireNonNegative(transform_tolerance, "transform_tolerance");
  requireNonNegative(tf_rate_hz, "tf_rate_hz");
  requireNonNegative(tf_lookup_timeout, "tf_lookup_timeout");
  requireNonNegative(max_odom_gap, "max_odom_gap");
  requireNonNegative(gate_mahalanobis, "gate_mahalanobis");
  if (confirm_frames < 1) throw Error("confirm_frames must be >= 1");
  requireNonNegative(max_frame_age, "max_frame_age");
  requirePositive(relocalize_timeout, "relocalize_timeout");
  requirePositive(diagnostics_window, "diagnostics_window");
  requireNonNegative(startup_delay, "startup_delay");
  requireNonNegative(learn_max_tf_gap, "learn_max_tf_gap");
  if (learn_frame_backlog < 1) throw Error("learn_frame_backlog must be >= 1");
  learning.validate();
  if (learn && !use_depth) throw Error("learn needs depth: use_depth must be true");
}

void readParameters(const ::ros::NodeHandle& private_nh, NodeOptions* node, PipelineOptions* pipeline,
                    std::vector<std::string>* unknown) {
  Reader r(private_nh);
  const std::function<void()> check = [node] { node->validate(); };
  r.read("model", &node->model, check);
  std::string mode = modeName(node->mode);
  r.read("mode", &mode, [&] {
    if (mode == "continuous")
      node->mode = Mode::kContinuous;
    else if (mode == "on_demand")
      node->mode = Mode::kOnDemand;
    else
      throw Error("'" + mode + "' is not a mode; use continuous or on_demand");
  });
  r.read("max_rate_hz", &node->max_rate_hz, check);
  r.read("lazy_subscribe", &node->lazy_subscribe, check);
  r.read("exact_sync", &node->exact_sync, check);
  r.read("use_depth", &node->use_depth, check);
  r.read("queue_size", &node->queue_size, check);
  r.read("max_sync_interval", &node->max_sync_interval, check);
  r.read("map_frame", &node->map_frame, check);
  r.read("odom_frame", &node->odom_frame, check);
  r.read("base_frame", &node->base_frame, check);
  r.read("map_from_model", &node->map_from_model, check);
  r.read("publish_tf", &node->publish_tf, check);
  r.read("transform_tolerance", &node->transform_tolerance, check);
  r.read("tf_rate_hz", &node->tf_rate_hz, check);
  r.read("tf_lookup_timeout", &node->tf_lookup_timeout, check);
  r.read("max_odom_gap", &node->max_odom_gap, check);
  r.read("gate_mahalanobis", &node->gate_mahalanobis, check);
  r.read("confirm_frames", &node->confirm_frames, check);
  r.read("max_frame_age", &node->max_frame_age, check);
  r.read("relocalize_timeout", &node->relocalize_timeout, check);
  r.read("diagnostics_window", &node->diagnostics_window, check);
  r.read("startup_delay", &node->startup_delay, check);
  r.read("learn", &node->learn, check);
  r.read("learn_structure", &node->learn_structure, check);
  r.read("learn_max_tf_gap", &node->learn_max_tf_gap, check);
  r.read("learn_frame_backlog", &node->learn_frame_backlog, check);
  for (const LearningOptionSpec& spec : learningOptionsTable())  // the learner's rows (learn_keyframe_distance, ...)
    std::visit([&](auto get) { r.read(spec.name, &get(node->learning), check); }, spec.field);
  readPipeline(r, pipeline);
  node->validate();
  pipeline->validate();
  if (unknown) *unknown = r.unknown();
}

btrf_relocalization::RelocalizerConfig toConfig(const NodeOptions& node, const PipelineOptions& pipeline) {
  btrf_relocalization::RelocalizerConfig c = btrf_relocalization::RelocalizerConfig::__getDefault__();
  const btrf_relocalization::RelocalizerConfig hi = btrf_relocalization::RelocalizerConfig::__getMax__();
  dynamic_reconfigure::Config msg;
  c.__toMessage__(msg);
  forEachKnob(&msg, [&](const std::string& name, double* value) {
    if (name == "max_rate_hz") {
      *value = node.max_rate_hz;
    } else if (const OptionSpec* spec = findOption(name)) {
      *value = numericValue(*spec, pipeline);
    }
  });
  c.__fromMessage__(msg);
  c.max_margin = std::min(c.max_margin, hi.max_margin);  // "above 510: fixed N_max" may be set higher than the cfg
  return c;
}

void applyConfig(const btrf_relocalization::RelocalizerConfig& c, NodeOptions* node, PipelineOptions* pipeline) {
  NodeOptions n = *node;
  PipelineOptions o = *pipeline;
  dynamic_reconfigure::Config msg;
  c.__toMessage__(msg);
  forEachKnob(&msg, [&](const std::string& name, double* value) {
    if (name == "max_rate_hz") {
      n.max_rate_hz = *value;
      return;
    }
    const OptionSpec* spec = findOption(name);
    if (!spec || !spec->runtime) throw Error("dynamic_reconfigure knob " + name + " is not a runtime option");
    setNumeric(*spec, *value, &o);
  });
  n.validate();
  o.validate();
  *node = n;
  *pipeline = o;
}

bool sameKnobs(const NodeOptions& node_a, const PipelineOptions& a, const NodeOptions& node_b,
               const PipelineOptions& b) {
  return node_a.max_rate_hz == node_b.max_rate_hz && sameOptions(a, b, true);
}

}  // namespace ros
}  // namespace btrf
