#pragma once
// Options of the ROS relocalizer beyond the pipelines' (PipelineOptions, whose knobs the options table lists),
// with their defaults (the only place they are written; config/relocalizer.yaml repeats them for users), and
// the reading of both from the private node handle.
#include <string>
#include <vector>

#include <ros/node_handle.h>

#include <btrf_relocalization/RelocalizerConfig.h>

#include "btrf/geometry/pose.h"
#include "btrf/learning/live_learning_options.h"
#include "btrf/pipeline/options.h"

namespace btrf {
namespace ros {

enum class Mode { kContinuous, kOnDemand };

struct NodeOptions {
  std::string model;              // model file; empty or unreadable: start without one (~load_model)
  Mode mode = Mode::kContinuous;  // param "continuous" | "on_demand"
  double max_rate_hz = 0.0;       // continuous mode: at most this many frames per second; 0: every frame
  // Subscribe to the camera topics only while they are needed: on_demand, while a relocalization is pending
  // (~relocalize, tracking_lost) and 2 s after; continuous, while publish_tf or an output (~pose, ~result,
  // ~inliers) has a subscriber. Not with learn (learning takes every frame). false: always subscribed.
  bool lazy_subscribe = true;
  bool exact_sync = false;        // ExactTime instead of ApproximateTime for image, camera_info, depth
  // false: subscribe to rgb/image and rgb/camera_info only (the RGB-only pipeline; needs an RGB model). With
  // an RGB model given in ~model, depth is never subscribed to.
  bool use_depth = true;
  int queue_size = 5;              // message_filters queue per topic
  double max_sync_interval = 0.1;  // s: approximate sync never pairs messages further apart; 0: no limit
  std::string map_frame = "map";
  std::string odom_frame = "odom";  // empty: publish map -> camera (or base) directly
  std::string base_frame;           // empty: ~pose is the camera's (the colour image's frame_id)
  // x y z qx qy qz qw: the model's world frame (the training poses' frame: a SLAM's or a dataset's, often an
  // optical frame with y down) placed in map_frame. Identity: the model's world frame is map_frame.
  std::vector<double> map_from_model = {0, 0, 0, 0, 0, 0, 1};
  bool publish_tf = true;
  double transform_tolerance = 0.1;  // s: map -> odom is future-dated by this much
  double tf_rate_hz = 20.0;          // map -> odom re-sent at this rate; 0: only on new poses
  double tf_lookup_timeout = 0.1;    // s: wait for odom -> camera at the image stamp
  // s: no map -> odom (nor base_frame pose) from a tf lookup that interpolated between samples of a moving
  // link further apart than this (odometry that dropped out or came late); 0: no check
  double max_odom_gap = 0.2;
  // Continuous mode with odom_frame: a pose moves map -> odom only when it agrees with the current map -> odom
  // and odometry: Mahalanobis d^2 of the difference under both poses' covariances at most gate_mahalanobis
  // (22.46: chi-square 6 dof, 99.9 %), or when confirm_frames consecutive rejected poses agree with each other
  // (a real jump: kidnapped). 0: no gate.
  double gate_mahalanobis = 22.46;
  int confirm_frames = 3;
  double max_frame_age = 0.5;        // s: ~relocalize uses the last frame when it is at most this old
  double relocalize_timeout = 1.0;   // s: ~relocalize waits this long for a frame when the request says 0
  double diagnostics_window = 10.0;  // s: rate, latency and success ratio over this window
  // s: wait this long before loading the model (a node that is slow to start, for testing that whatever feeds it
  // waits for ~ready instead of a fixed delay); 0: none
  double startup_delay = 0.0;

  // Live learning (docs/learning.md, "Learning live"): the leaves of learn_structure (empty: model) are emptied
  // and refilled from the frames whose SLAM pose map_frame <- camera is in tf at the image stamp; the other
  // frames (no pose, stale, across a gap, tracking_lost true, ~relocalize) are relocalized with what was learned.
  bool learn = false;
  std::string learn_structure;          // RGB-D model file whose split nodes are kept; empty: ~model
  double learn_max_tf_gap = 0.25;       // s: no learning from a pose interpolated across a wider gap, or older
  // Frames waiting for the worker while learning, at most (the oldest dropped beyond): it catches up after waiting
  // on tf at a loss of tracking or installing a model, where it dropped all but the latest before. 1: the latest only.
  int learn_frame_backlog = 4;
  // The learn_* parameters of the learner itself (keyframes, refilling, retraining, the complete model), one
  // field each in btrf::LiveLearningOptions, read through its options table (learning/live_learning_options.h).
  LiveLearningOptions learning;

  void validate() const;  // throws btrf::Error naming the parameter
  Pose mapFromModel() const;  // map_from_model as a transform (quaternion normalized); validate() first
};

const char* modeName(Mode mode);

// Reads every parameter once from the private handle. A parameter that is absent keeps the struct's value;
// one of the wrong type or out of range throws btrf::Error naming it ("~num_pixels: ...").
// unknown, when given, receives the private parameters that are not the relocalizer's (typos), for a warning.
// The pipelines' parameters are the rows of the options table (btrf/pipeline/options_table.h).
void readParameters(const ::ros::NodeHandle& private_nh, NodeOptions* node, PipelineOptions* pipeline,
                    std::vector<std::string>* unknown = nullptr);

// dynamic_reconfigure (cfg/Relocalizer.cfg): the runtime rows of the options table and max_rate_hz, under the
// parameters' names. toConfig() fills a config from the options; applyConfig() writes the config's knobs into
// copies of the options and validates them (throws btrf::Error naming the problem; *node and *pipeline are then
// unchanged; a cfg knob that is neither in the table nor max_rate_hz is an error). sameKnobs(): whether two sets
// of options agree on every runtime knob.
btrf_relocalization::RelocalizerConfig toConfig(const NodeOptions& node, const PipelineOptions& pipeline);
void applyConfig(const btrf_relocalization::RelocalizerConfig& config, NodeOptions* node, PipelineOptions* pipeline);
bool sameKnobs(const NodeOptions& node_a, const PipelineOptions& a, const NodeOptions& node_b,
               const PipelineOptions& b);

}  // namespace ros
}  // namespace btrf
