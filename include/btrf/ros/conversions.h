#pragma once
// Conversions between ROS messages and the core's types. Every function that reads a message throws
// btrf::Error with a reason that names the offending field; none of them needs a running master.
#include <string>
#include <vector>

#include <geometry_msgs/Pose.h>
#include <geometry_msgs/Transform.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "btrf/geometry/frame.h"
#include "btrf/geometry/camera.h"
#include "btrf/geometry/pose.h"
#include "btrf/geometry/pose_uncertainty.h"

namespace btrf {
namespace ros {

using Covariance6d = Eigen::Matrix<double, 6, 6>;

// Pinhole model of a camera_info (distortion ignored: see hasDistortion): K for raw images; P's left 3x3 when
// `rectified` (the image topic carries rectified images, REP-104; a zero P falls back to K). Binning and ROI
// scale and shift both (image_geometry::PinholeCameraModel), and the image must have the reduced size.
// width/height of 0 in the message (some drivers) take the image size. Throws on non-finite or non-positive
// focal lengths, a non-finite principal point, or a size different from the image's.
CameraModel cameraModelFromInfo(const sensor_msgs::CameraInfo& info, int image_width, int image_height,
                                bool rectified = false);

// True for the image topics of rectified images as image_proc names them (image_rect, image_rect_color, ...).
bool isRectifiedTopic(const std::string& topic);

// True when D holds a non-zero coefficient (the core's model is distortion-free).
bool hasDistortion(const sensor_msgs::CameraInfo& info);

// What a user should know once about a camera_info against the model's camera (empty strings: nothing): a focal
// length that differs from the training one (offsets are scaled), distortion (ignored: rectified images expected).
struct CameraNotes {
  std::string info, warning;
};
CameraNotes cameraNotes(const sensor_msgs::CameraInfo& info, const CameraModel& frame_camera,
                        const CameraModel& model_camera);

// Colour image as 8-bit BGR: bgr8 is wrapped without a copy (the result shares the message's buffer and is
// valid while the message lives); rgb8 and mono8 are converted. Any row step >= width * channels.
// Throws on any other encoding, on a step too small or data shorter than step * height.
cv::Mat colorToBgr(const sensor_msgs::Image& image);

// Depth image in metres (CV_32FC1, NaN where invalid) through btrf::depthToMetres: 16UC1 (or mono16)
// millimetres with 0 invalid, 32FC1 metres with non-finite invalid (REP-118). Big-endian data is swapped.
cv::Mat depthToMetres(const sensor_msgs::Image& image);

// The frame the core relocalizes: colour, depth (when given; nullptr: RGB only) and camera model. Throws
// when the colour and depth sizes differ or on any error above.
RgbdFrame frameFromMessages(const sensor_msgs::Image& color, const sensor_msgs::CameraInfo& info,
                            const sensor_msgs::Image* depth, bool rectified = false);

// The other way: the messages a driver would publish for a frame (bag writers, test publishers, the soak).
struct FrameMessages {
  sensor_msgs::Image color;     // options.color_encoding, rows padded by options.row_padding bytes
  sensor_msgs::Image depth;     // empty (no encoding) when the frame has no depth
  sensor_msgs::CameraInfo info;  // K, R = I, P of frame.camera; plumb_bob with zero D
};
struct FrameMessageOptions {
  bool depth_millimetres = true;  // 16UC1 millimetres (0 invalid, and beyond 65.535 m); false: 32FC1 metres
  std::string color_encoding = "bgr8";  // bgr8, rgb8, bgra8, rgba8, mono8 or yuv422 (UYVY)
  int row_padding = 0;  // bytes after each colour row
};
FrameMessages frameToMessages(const RgbdFrame& frame, const std_msgs::Header& header,
                              const FrameMessageOptions& options = {});

geometry_msgs::Pose poseToMsg(const Pose& pose);
Pose poseFromMsg(const geometry_msgs::Pose& msg);
geometry_msgs::Transform transformToMsg(const Pose& pose);
Pose transformFromMsg(const geometry_msgs::Transform& msg);

// The core's world-side covariance as ROS wants it, the covariance of the pose's own position and of the
// rotation about the parent's fixed axes (btrf/geometry/pose_uncertainty.h).
using btrf::covarianceForPosition;

// A world-side covariance (as above) of a pose in the model's frame, as the world-side covariance of the same
// pose in the parent frame, parent_from_model = (R, p): the perturbation x -> x + dt + dtheta x x of model points
// is y -> y + (R dt + p x R dtheta) + R dtheta x y in the parent, so cov' = B cov B^T, B = [R, [p]x R; 0, R].
Covariance6d worldSideInParent(const Covariance6d& world_side, const Pose& parent_from_model);

// Points as an unorganized PointCloud2 (height 1) with float32 fields x, y, z.
sensor_msgs::PointCloud2 pointsToCloud(const std::vector<Eigen::Vector3f>& points, const std_msgs::Header& header);

// Row-major 6x6 as the 36 doubles of geometry_msgs/PoseWithCovariance.
void covarianceToMsg(const Covariance6d& covariance, boost::array<double, 36>* out);

}  // namespace ros
}  // namespace btrf
