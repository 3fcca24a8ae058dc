#include "btrf/ros/conversions.h"

#include <algorithm>
#include <cstdio>
#include <cstring>

#include <cmath>
#include <sstream>

#include <boost/make_shared.hpp>
#include <cv_bridge/cv_bridge.h>
#include <image_geometry/pinhole_camera_model.h>
#include <sensor_msgs/image_encodings.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "btrf/error.h"
#include "btrf/geometry/depth.h"

namespace btrf {
namespace ros {
namespace {

namespace enc = sensor_msgs::image_encodings;

// Wraps the message buffer (no copy) after checking that step and data size fit the image.
cv::Mat wrap(const sensor_msgs::Image& image, int cv_type, int bytes_per_pixel, const std::string& what) {
  if (image.width == 0 || image.height == 0) throw Error(what + " image is empty (" + image.encoding + ")");
  if (image.width > 65535 || image.height > 65535) {  // the core's limit, and far inside cv::Mat's int sizes
    std::ostringstream s;
    s << what << " image is " << image.width << "x" << image.height << ": more than 65535 pixels a side";
    throw Error(s.str());
  }
  const size_t channel_bytes = CV_ELEM_SIZE1(cv_type);
  if (image.step % channel_bytes != 0) {
    std::ostringstream s;
    s << what << " image: step " << image.step << " is not a multiple of " << channel_bytes << " bytes ("
      << image.encoding << ")";
    throw Error(s.str());
  }
  const size_t row_bytes = static_cast<size_t>(image.width) * bytes_per_pixel;
  if (image.step < row_bytes) {
    std::ostringstream s;
    s << what << " image: step " << image.step << " is smaller than width * " << bytes_per_pixel << " = " << row_bytes
      << " bytes";
    throw Error(s.str());
  }
  const size_t needed = static_cast<size_t>(image.step) * (image.height - 1) + row_bytes;
  if (image.data.size() < needed) {
    std::ostringstream s;
    s << what << " image: " << image.data.size() << " bytes of data, " << image.width << "x" << image.height
      << " with step " << image.step << " needs " << needed;
    throw Error(s.str());
  }
  return cv::Mat(static_cast<int>(image.height), static_cast<int>(image.width), cv_type,
                 const_cast<uint8_t*>(image.data.data()), image.step);
}

}  // namespace

CameraModel cameraModelFromInfo(const sensor_msgs::CameraInfo& info, int image_width, int image_height,
                                bool rectified) {
  // image_geometry applies binning and ROI to K and P (a binned or cropped image has its own intrinsics); with
  // neither, and width/height 0 (some drivers), the message is read as it is.
  const bool unbinned = info.binning_x <= 1 && info.binning_y <= 1;
  const bool no_roi = info.roi.width == 0 && info.roi.height == 0 && info.roi.x_offset == 0 && info.roi.y_offset == 0;
  double fx = info.K[0], fy = info.K[4], cx = info.K[2], cy = info.K[5];
  double px = info.P[0], py = info.P[5], pcx = info.P[2], pcy = info.P[6];
  CameraModel camera;
  camera.width = info.width > 0 ? static_cast<int>(info.width) : image_width;
  camera.height = info.height > 0 ? static_cast<int>(info.height) : image_height;
  if (!(unbinned && no_roi) && info.width > 0 && info.height > 0) {
    image_geometry::PinholeCameraModel model;
    try {
      model.fromCameraInfo(info);
    } catch (const std::exception& e) {
      throw Error(std::string("camera_info: ") + e.what());
    }
    const cv::Matx33d& k = model.intrinsicMatrix();
    const cv::Matx34d& p = model.projectionMatrix();
    fx = k(0, 0), fy = k(1, 1), cx = k(0, 2), cy = k(1, 2);
    px = p(0, 0), py = p(1, 1), pcx = p(0, 2), pcy = p(1, 2);
    const cv::Size reduced = model.reducedResolution();
    camera.width = reduced.width;
    camera.height = reduced.height;
  }
  // A rectified image's camera matrix is P's left 3x3 (REP-104); K describes the raw image. Drivers that leave P
  // zero get K.
  const bool use_p = rectified && px > 0.0 && py > 0.0;
  if (use_p) fx = px, fy = py, cx = pcx, cy = pcy;
  camera.fx = fx;
  camera.fy = fy;
  camera.cx = cx;
  camera.cy = cy;
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(camera.fx) || !positive(camera.fy) || !std::isfinite(camera.cx) || !std::isfinite(camera.cy)) {
    std::ostringstream s;
    s << "camera_info: invalid intrinsics " << (use_p ? "P" : "K") << " (fx=" << camera.fx
      << " fy=" << camera.fy << " cx=" << camera.cx << " cy=" << camera.cy
      << "): focal lengths must be positive and finite";
    throw Error(s.str());
  }
  if (camera.width != image_width || camera.height != image_height) {
    std::ostringstream s;
    s << "camera_info is " << camera.width << "x" << camera.height;
    if (!(unbinned && no_roi)) s << " after binning and ROI";
    s << " but the colour image is " << image_width << "x" << image_height;
    throw Error(s.str());
  }
  return camera;
}

bool isRectifiedTopic(const std::string& topic) {
  const size_t slash = topic.find_last_of('/');
  const std::string name = slash == std::string::npos ? topic : topic.substr(slash + 1);
  return name.rfind("image_rect", 0) == 0;
}

bool hasDistortion(const sensor_msgs::CameraInfo& info) {
  for (double d : info.D)
    if (d != 0.0) return true;
  return false;
}

cv::Mat colorToBgr(const sensor_msgs::Image& image) {
  // 8-bit colour, grey, Bayer and YUV 4:2:2 (UYVY) as the camera drivers publish them (ZED, Azure Kinect:
  // bgra8; USB cameras: yuv422; raw industrial cameras: bayer_*), converted by cv_bridge after the size and
  // step checks; bgr8 is wrapped without a copy.
  const std::string& e = image.encoding;
  const bool supported = e == enc::YUV422 || ((enc::isColor(e) || enc::isMono(e) || enc::isBayer(e)) &&
                                              enc::bitDepth(e) == 8);
  if (!supported)
    throw Error("colour image has encoding '" + e +
                "'; expected bgr8, rgb8, bgra8, rgba8, mono8, yuv422 or bayer_*8 (8 bits per channel)");
  const int cv_type = cv_bridge::getCvType(e);
  const cv::Mat raw = wrap(image, cv_type, CV_ELEM_SIZE(cv_type), "colour");
  if (e == enc::BGR8) return raw;
  try {
    const cv_bridge::CvImageConstPtr in = boost::make_shared<const cv_bridge::CvImage>(image.header, e, raw);
    return cv_bridge::cvtColor(in, enc::BGR8)->image;
  } catch (const std::exception& ex) {  // cv_bridge::Exception, cv::Exception
    throw Error("colour image (" + e + "): cannot convert to bgr8: " + ex.what());
  }
}

cv::Mat depthToMetres(const sensor_msgs::Image& image) {
  cv::Mat raw;
  if (image.encoding == enc::TYPE_16UC1 || image.encoding == enc::MONO16) {
    raw = wrap(image, CV_16UC1, 2, "depth");
    if (image.is_bigendian) {
      cv::Mat swapped(raw.size(), CV_16UC1);
      for (int r = 0; r < raw.rows; ++r) {
        const uint16_t* in = raw.ptr<uint16_t>(r);
        uint16_t* out = swapped.ptr<uint16_t>(r);
        for (int c = 0; c < raw.cols; ++c) out[c] = static_cast<uint16_t>((in[c] >> 8) | (in[c] << 8));
      }
      raw = swapped;
    }
  } else if (image.encoding == enc::TYPE_32FC1) {
    raw = wrap(image, CV_32FC1, 4, "depth");
    if (image.is_bigendian) {
      cv::Mat swapped(raw.size(), CV_32FC1);
      for (int r = 0; r < raw.rows; ++r) {
        const uint8_t* in = raw.ptr<uint8_t>(r);
        uint8_t* out = swapped.ptr<uint8_t>(r);
        for (int c = 0; c < raw.cols * 4; c += 4)
          for (int b = 0; b < 4; ++b) out[c + b] = in[c + 3 - b];
      }
      raw = swapped;
    }
  } else {
    throw Error("depth image has encoding '" + image.encoding +
                "'; expected 16UC1 (millimetres) or 32FC1 (metres), REP-118");
  }
  return btrf::depthToMetres(raw, kMillimetre);
}

RgbdFrame frameFromMessages(const sensor_msgs::Image& color, const sensor_msgs::CameraInfo& info,
                            const sensor_msgs::Image* depth, bool rectified) {
  RgbdFrame frame;
  std::ostringstream name;
  name << (color.header.frame_id.empty() ? "image" : color.header.frame_id) << "@" << color.header.stamp.sec << "."
       << color.header.stamp.nsec;
  frame.name = name.str();
  frame.color = colorToBgr(color);
  frame.camera = cameraModelFromInfo(info, frame.color.cols, frame.color.rows, rectified);
  if (depth) {
    if (depth->width != color.width || depth->height != color.height) {
      std::ostringstream s;
      s << "colour image is " << color.width << "x" << color.height << " but depth is " << depth->width << "x"
        << depth->height << " (depth must be registered to the colour camera)";
      throw Error(s.str());
    }
    frame.depth = depthToMetres(*depth);
  }
  frame.validate();
  return frame;
}

geometry_msgs::Pose poseToMsg(const Pose& pose) {
  geometry_msgs::Pose msg;
  const Eigen::Quaterniond q(pose.rotation());
  msg.position.x = pose.translation().x();
  msg.position.y = pose.translation().y();
  msg.position.z = pose.translation().z();
  msg.orientation.x = q.x();
  msg.orientation.y = q.y();
  msg.orientation.z = q.z();
  msg.orientation.w = q.w();
  return msg;
}

Pose poseFromMsg(const geometry_msgs::Pose& msg) {
  Pose pose = Pose::Identity();
  pose.linear() = Eigen::Quaterniond(msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z)
                      .normalized()
                      .toRotationMatrix();
  pose.translation() = Eigen::Vector3d(msg.position.x, msg.position.y, msg.position.z);
  return pose;
}

geometry_msgs::Transform transformToMsg(const Pose& pose) {
  const geometry_msgs::Pose p = poseToMsg(pose);
  geometry_msgs::Transform msg;
  msg.translation.x = p.position.x;
  msg.translation.y = p.position.y;
  msg.translation.z = p.position.z;
  msg.rotation = p.orientation;
  return msg;
}

Pose transformFromMsg(const geometry_msgs::Transform& msg) {
  geometry_msgs::Pose p;
  p.position.x = msg.translation.x;
  p.position.y = msg.translation.y;
  p.position.z = msg.translation.z;
  p.orientation = msg.rotation;
  return poseFromMsg(p);
}

Covariance6d worldSideInParent(const Covariance6d& world_side, const Pose& parent_from_model) {
  const Eigen::Matrix3d r = parent_from_model.linear();
  const Eigen::Vector3d p = parent_from_model.translation();
  Eigen::Matrix3d px;
  px << 0, -p.z(), p.y(), p.z(), 0, -p.x(), -p.y(), p.x(), 0;  // [p]x
  Covariance6d b = Covariance6d::Zero();
  b.block<3, 3>(0, 0) = r;
  b.block<3, 3>(0, 3) = px * r;
  b.block<3, 3>(3, 3) = r;
  const Covariance6d cov = b * world_side * b.transpose();
  return 0.5 * (cov + cov.transpose());
}

sensor_msgs::PointCloud2 pointsToCloud(const std::vector<Eigen::Vector3f>& points, const std_msgs::Header& header) {
  sensor_msgs::PointCloud2 cloud;
  cloud.header = header;
  sensor_msgs::PointCloud2Modifier modifier(cloud);
  modifier.setPointCloud2FieldsByString(1, "xyz");
  modifier.resize(points.size());
  sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
  for (const Eigen::Vector3f& p : points) {
    *x = p.x();
    *y = p.y();
    *z = p.z();
    ++x;
    ++y;
    ++z;
  }
  return cloud;
}

void covarianceToMsg(const Covariance6d& covariance, boost::array<double, 36>* out) {
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) (*out)[r * 6 + c] = covariance(r, c);
}

namespace {

// BGR as UYVY 4:2:2 with BT.601 video-range coefficients (Y 16-235), the inverse of what cv_bridge and OpenCV's
// COLOR_YUV2BGR_UYVY decode; U and V of each pixel pair from their mean colour.
cv::Mat bgrToUyvy(const cv::Mat& bgr) {
  const auto clamp = [](double v) { return static_cast<uint8_t>(std::min(255.0, std::max(0.0, std::round(v)))); };
  cv::Mat out(bgr.rows, bgr.cols, CV_8UC2);
  for (int r = 0; r < bgr.rows; ++r)
    for (int c = 0; c + 1 < bgr.cols; c += 2) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(r, c), q = bgr.at<cv::Vec3b>(r, c + 1);
      const auto luma = [](const cv::Vec3b& x) { return 16.0 + 0.257 * x[2] + 0.504 * x[1] + 0.098 * x[0]; };
      const double B = (p[0] + q[0]) / 2.0, G = (p[1] + q[1]) / 2.0, R = (p[2] + q[2]) / 2.0;
      const double u = 128.0 - 0.148 * R - 0.291 * G + 0.439 * B, v = 128.0 + 0.439 * R - 0.368 * G - 0.071 * B;
      out.at<cv::Vec2b>(r, c) = cv::Vec2b(clamp(u), clamp(luma(p)));
      out.at<cv::Vec2b>(r, c + 1) = cv::Vec2b(clamp(v), clamp(luma(q)));
    }
  return out;
}

cv::Mat encodeColor(const cv::Mat& bgr, const std::string& encoding) {
  cv::Mat out;
  if (encoding == enc::BGR8) return bgr;
  if (encoding == enc::RGB8) cv::cvtColor(bgr, out, cv::COLOR_BGR2RGB);
  else if (encoding == enc::BGRA8) cv::cvtColor(bgr, out, cv::COLOR_BGR2BGRA);
  else if (encoding == enc::RGBA8) cv::cvtColor(bgr, out, cv::COLOR_BGR2RGBA);
  else if (encoding == enc::MONO8) cv::cvtColor(bgr, out, cv::COLOR_BGR2GRAY);
  else if (encoding == enc::YUV422) out = bgrToUyvy(bgr);
  else throw Error("frameToMessages: cannot write colour encoding '" + encoding + "'");
  return out;
}

sensor_msgs::Image colorMessage(const cv::Mat& bgr, const std_msgs::Header& header, const std::string& encoding,
                                int padding) {
  const cv::Mat pixels = encodeColor(bgr, encoding);
  const size_t row_bytes = static_cast<size_t>(pixels.cols) * pixels.elemSize();
  sensor_msgs::Image m;
  m.header = header;
  m.width = pixels.cols;
  m.height = pixels.rows;
  m.encoding = encoding;
  m.step = static_cast<uint32_t>(row_bytes + padding);
  m.data.assign(size_t(m.step) * m.height, 0);
  for (int r = 0; r < pixels.rows; ++r) std::memcpy(&m.data[size_t(r) * m.step], pixels.ptr(r), row_bytes);
  return m;
}

sensor_msgs::Image depthMessage(const cv::Mat& metres, const std_msgs::Header& header, bool millimetres) {
  sensor_msgs::Image m;
  m.header = header;
  m.width = metres.cols;
  m.height = metres.rows;
  m.encoding = millimetres ? "16UC1" : "32FC1";
  m.step = metres.cols * (millimetres ? 2 : 4);
  m.data.resize(size_t(m.step) * m.height);
  for (int r = 0; r < metres.rows; ++r) {
    const float* in = metres.ptr<float>(r);
    uint8_t* row = &m.data[size_t(r) * m.step];
    if (!millimetres) {
      std::memcpy(row, in, m.step);
      continue;
    }
    uint16_t* out = reinterpret_cast<uint16_t*>(row);
    for (int c = 0; c < metres.cols; ++c) {
      const double mm = std::round(double(in[c]) * 1000.0);
      out[c] = (std::isfinite(mm) && mm > 0 && mm <= 65535) ? uint16_t(mm) : 0;
    }
  }
  return m;
}

}  // namespace

FrameMessages frameToMessages(const RgbdFrame& frame, const std_msgs::Header& header,
                              const FrameMessageOptions& options) {
  if (frame.color.type() != CV_8UC3) throw Error("frameToMessages: the colour image must be 8-bit BGR");
  if (!frame.depth.empty() && frame.depth.type() != CV_32FC1)
    throw Error("frameToMessages: the depth image must be 32-bit float metres");
  FrameMessages m;
  m.color = colorMessage(frame.color, header, options.color_encoding, options.row_padding);
  if (!frame.depth.empty()) m.depth = depthMessage(frame.depth, header, options.depth_millimetres);
  const CameraModel& c = frame.camera;
  m.info.header = header;
  m.info.width = c.width;
  m.info.height = c.height;
  m.info.distortion_model = "plumb_bob";
  m.info.D.assign(5, 0.0);
  m.info.K = {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
  m.info.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.info.P = {c.fx, 0, c.cx, 0, 0, c.fy, c.cy, 0, 0, 0, 1, 0};
  return m;
}

CameraNotes cameraNotes(const sensor_msgs::CameraInfo& info, const CameraModel& frame_camera,
                        const CameraModel& model_camera) {
  CameraNotes notes;
  const double scale = frame_camera.fx / model_camera.fx;
  char line[200];
  if (std::abs(scale - 1.0) > 1e-3) {
    std::snprintf(line, sizeof line,
                  "camera_info fx = %.2f differs from the model's training fx = %.2f: feature offsets are scaled by "
                  "%.4f",
                  frame_camera.fx, model_camera.fx, scale);
    notes.info = line;
  }
  if (hasDistortion(info))
    notes.warning =
        "camera_info has non-zero distortion coefficients: the relocalizer assumes rectified images (subscribe to "
        "image_rect topics); distortion is ignored";
  return notes;
}

}  // namespace ros
}  // namespace btrf
