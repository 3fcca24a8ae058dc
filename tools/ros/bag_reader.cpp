// Training frames from a driver + SLAM recording (see bag_reader.h).
#include "bag_reader.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <limits>
#include <sstream>

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <tf2/buffer_core.h>
#include <tf2/exceptions.h>
#include <tf2_msgs/TFMessage.h>

#include "btrf/dataset/flat_writer.h"
#include "btrf/error.h"
#include "btrf/geometry/depth.h"
#include "btrf/ros/conversions.h"
#include "btrf/ros/sampled_tf_listener.h"

namespace btrf {
namespace bag {

void BagReaderOptions::validate() const {
  if (rgb_topic.empty() || depth_topic.empty() || info_topic.empty())
    throw Error("the colour, depth and camera_info topics must be given");
  if (map_frame.empty()) throw Error("the map frame must be given");
  if (!(std::isfinite(max_tf_gap_s) && max_tf_gap_s > 0.0))
    throw Error("--max-tf-gap must be > 0 seconds (got " + std::to_string(max_tf_gap_s) + ")");
  if (!(std::isfinite(max_depth_offset_s) && max_depth_offset_s >= 0.0))
    throw Error("the depth offset must be >= 0 seconds (got " + std::to_string(max_depth_offset_s) + ")");
  if (max_keyframes < 0) throw Error("--max-keyframes must be >= 0");
  keyframes.validate();
}

std::string BagReadSummary::text() const {
  std::ostringstream s;
  s << "  colour images read:              " << images << "\n"
    << "  keyframes kept:                  " << keyframes << "\n"
    << "  skipped, not a keyframe (motion): " << not_keyframe << "\n"
    << "  skipped, tf gap (tracking lost):  " << tf_gap << "\n"
    << "  skipped, tf extrapolated:         " << extrapolated << "\n"
    << "  skipped, no tf chain:             " << no_tf_chain << "\n"
    << "  skipped, no depth image near:     " << no_depth << "\n"
    << "  skipped, before any camera_info:  " << no_camera_info << "\n"
    << "  skipped, unreadable image:        " << bad_image;
  if (!first_bad_image.empty()) s << " (first: " << first_bad_image << ")";
  if (over_cap) s << "\n  not read, past --max-keyframes:   " << over_cap;
  if (!depth_frame_note.empty()) s << "\n  note: " << depth_frame_note;
  return s.str();
}

// ------------------------------------------------------------------ BagTf

struct BagTf::Impl {
  tf2::BufferCore buffer;
  btrf::ros::SampleRecord samples;
  size_t count = 0;
  explicit Impl(const ::ros::Duration& cache) : buffer(cache) {}
};

BagTf::BagTf(const rosbag::Bag& bag) {
  rosbag::View all(bag);
  const ::ros::Duration length = all.size() ? all.getEndTime() - all.getBeginTime() : ::ros::Duration(0);
  // Everything stays: the cache spans the bag (tf2 prunes samples older than the newest less the cache time).
  const ::ros::Duration keep = length + ::ros::Duration(3600.0);
  impl_ = std::make_unique<Impl>(keep);
  rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{"/tf", "tf", "/tf_static", "tf_static"}));
  for (const rosbag::MessageInstance& m : view) {
    const tf2_msgs::TFMessage::ConstPtr tf = m.instantiate<tf2_msgs::TFMessage>();
    if (!tf) continue;
    const bool is_static = m.getTopic().find("tf_static") != std::string::npos;
    for (const geometry_msgs::TransformStamped& t : tf->transforms) {
      try {
        if (!impl_->buffer.setTransform(t, "bag", is_static)) continue;
      } catch (const tf2::TransformException&) {
        continue;  // a malformed transform (NaN, empty frame): tf2 rejects it, as in the node
      }
      ++impl_->count;
      if (!is_static) impl_->samples[t.child_frame_id].add(t.header.stamp, keep);
    }
  }
}

BagTf::~BagTf() = default;

size_t BagTf::transforms() const {
  return impl_->count;
}

std::optional<Eigen::Matrix4d> BagTf::lookup(const std::string& parent, const std::string& child,
                                             const ::ros::Time& stamp, double max_gap_s, Status* status,
                                             std::string* why) const {
  geometry_msgs::TransformStamped t;
  try {
    t = impl_->buffer.lookupTransform(parent, child, stamp);
  } catch (const tf2::ExtrapolationException& e) {
    *status = Status::Extrapolated;
    if (why) *why = e.what();
    return std::nullopt;
  } catch (const tf2::TransformException& e) {
    *status = Status::NoChain;
    if (why) *why = e.what();
    return std::nullopt;
  }
  const double gap = btrf::ros::interpolationGap(impl_->buffer, impl_->samples, parent, child, stamp);
  if (gap > max_gap_s) {
    *status = Status::Gap;
    if (why) *why = "tf samples " + std::to_string(gap) + " s apart";
    return std::nullopt;
  }
  *status = Status::Ok;
  return btrf::ros::transformFromMsg(t.transform).matrix();
}

// ------------------------------------------------------------------ readBagFrames
namespace {

// A colour or depth image as the node would receive it, from a raw or a compressed message.
struct ImageMsg {
  ::ros::Time stamp;
  std::string frame_id;
  sensor_msgs::Image::ConstPtr raw;
  sensor_msgs::CompressedImage::ConstPtr compressed;
};

std::optional<ImageMsg> imageOf(const rosbag::MessageInstance& m) {
  ImageMsg out;
  if (sensor_msgs::Image::ConstPtr raw = m.instantiate<sensor_msgs::Image>()) {
    out.stamp = raw->header.stamp;
    out.frame_id = raw->header.frame_id;
    out.raw = raw;
    return out;
  }
  if (sensor_msgs::CompressedImage::ConstPtr c = m.instantiate<sensor_msgs::CompressedImage>()) {
    out.stamp = c->header.stamp;
    out.frame_id = c->header.frame_id;
    out.compressed = c;
    return out;
  }
  return std::nullopt;
}

cv::Mat decodeColor(const ImageMsg& image) {
  if (image.raw) return btrf::ros::colorToBgr(*image.raw).clone();
  const cv::Mat data(1, static_cast<int>(image.compressed->data.size()), CV_8UC1,
                     const_cast<uint8_t*>(image.compressed->data.data()));
  cv::Mat bgr;
  try {
    bgr = cv::imdecode(data, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    throw Error("compressed colour image (" + image.compressed->format + ") cannot be decoded: " + e.what());
  }
  if (bgr.empty()) throw Error("compressed colour image (" + image.compressed->format + ") cannot be decoded");
  return bgr;
}

cv::Mat decodeDepth(const ImageMsg& image) {
  if (image.raw) return btrf::ros::depthToMetres(*image.raw).clone();
  // compressed_depth_image_transport: a 12-byte header (format, two floats of depth quantization) and a PNG.
  const std::string& format = image.compressed->format;
  if (format.find("compressedDepth") == std::string::npos || format.find("16UC1") == std::string::npos)
    throw Error("compressed depth format '" + format + "': only 16UC1 compressedDepth (PNG) is read");
  const std::vector<uint8_t>& bytes = image.compressed->data;
  if (bytes.size() <= 12) throw Error("compressed depth image is too short");
  const cv::Mat data(1, static_cast<int>(bytes.size() - 12), CV_8UC1, const_cast<uint8_t*>(bytes.data() + 12));
  cv::Mat raw;
  try {
    raw = cv::imdecode(data, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error(std::string("compressed depth image cannot be decoded: ") + e.what());
  }
  if (raw.empty() || raw.type() != CV_16UC1) throw Error("compressed depth image is not a 16-bit PNG");
  return btrf::depthToMetres(raw, kMillimetre);
}

bool sameIntrinsics(const CameraModel& a, const CameraModel& b) {
  const auto near = [](double x, double y) { return std::abs(x - y) <= 1e-6 * std::max(1.0, std::abs(x)); };
  return a.width == b.width && a.height == b.height && near(a.fx, b.fx) && near(a.fy, b.fy) && near(a.cx, b.cx) &&
         near(a.cy, b.cy);
}

class Reader {
 public:
  Reader(const BagReaderOptions& o, const BagTf& tf, BagReadSummary* s, BagFrames* out)
      : o_(o), tf_(tf), s_(s), out_(out), keyframes_(o.keyframes) {}

  void onInfo(const sensor_msgs::CameraInfo::ConstPtr& info) { info_ = info; }

  void onDepth(ImageMsg depth) {
    depths_.push_back(std::move(depth));
    while (depths_.size() > 200) depths_.pop_front();
    resolve(false);
  }

  void onColor(ImageMsg color, const ::ros::Time& bag_time) {
    const int64_t index = s_->images++;
    if (!info_) {
      ++s_->no_camera_info;
      return;
    }
    pending_.push_back(Pending{std::move(color), info_, index, bag_time});
    resolve(false, bag_time);
  }

  void finish() { resolve(true); }
  bool full() const { return o_.max_keyframes > 0 && s_->keyframes >= o_.max_keyframes; }

 private:
  struct Pending {
    ImageMsg color;
    sensor_msgs::CameraInfo::ConstPtr info;
    int64_t index;
    ::ros::Time bag_time;  // when the recorder received it: bag times are compared with bag times only
  };

  // Resolves the pending colour images that no later depth image can pair better: when a depth image at or after
  // stamp + offset was seen, when the bag is a second past the image's own bag time, or at the end. (Not the
  // bag time against the header stamp: a bag recorded while another bag played, or on a machine whose clock
  // differs from the camera's, has bag times far from the stamps, and every image would be resolved before its
  // depth arrived.)
  void resolve(bool at_end, const ::ros::Time& bag_time = ::ros::Time(0)) {
    const ::ros::Duration tolerance = ::ros::Duration(o_.max_depth_offset_s);
    const ::ros::Time latest_depth = depths_.empty() ? ::ros::Time(0) : depths_.back().stamp;
    while (!pending_.empty()) {
      const ::ros::Time stamp = pending_.front().color.stamp;
      const bool depth_past = !depths_.empty() && latest_depth >= stamp + tolerance;
      const bool bag_past =
          !bag_time.isZero() && bag_time > pending_.front().bag_time + ::ros::Duration(1.0) + tolerance;
      if (!(at_end || depth_past || bag_past)) break;
      process(pending_.front());
      pending_.pop_front();
    }
    // Depth images older than anything that may still pair with them.
    const ::ros::Time oldest = pending_.empty() ? latest_depth : pending_.front().color.stamp;
    while (depths_.size() > 1 && depths_.front().stamp + tolerance < oldest - ::ros::Duration(1.0))
      depths_.pop_front();
  }

  void process(const Pending& p) {
    if (full()) {
      ++s_->over_cap;
      return;
    }
    const std::string camera_frame = o_.camera_frame.empty() ? p.color.frame_id : o_.camera_frame;
    if (camera_frame.empty()) {
      ++s_->no_tf_chain;
      if (s_->first_bad_image.empty()) s_->first_bad_image = "image without frame_id: pass --camera-frame";
      return;
    }
    BagTf::Status status;
    const std::optional<Eigen::Matrix4d> pose = tf_.lookup(o_.map_frame, camera_frame, p.color.stamp,
                                                          o_.max_tf_gap_s, &status);
    if (!pose) {
      if (status == BagTf::Status::Gap) ++s_->tf_gap;
      else if (status == BagTf::Status::Extrapolated) ++s_->extrapolated;
      else ++s_->no_tf_chain;
      return;
    }
    // Nearest depth image in time.
    const ImageMsg* depth = nullptr;
    double best = std::numeric_limits<double>::infinity();
    for (const ImageMsg& d : depths_) {
      const double dt = std::abs((d.stamp - p.color.stamp).toSec());
      if (dt < best) {
        best = dt;
        depth = &d;
      }
    }
    if (!depth || best > o_.max_depth_offset_s + 1e-9) {
      ++s_->no_depth;
      return;
    }
    if (!keyframes_.accept(*pose)) {
      ++s_->not_keyframe;
      return;
    }
    RgbdFrame frame;
    try {
      frame.color = decodeColor(p.color);
      frame.depth = decodeDepth(*depth);
      frame.camera = btrf::ros::cameraModelFromInfo(*p.info, frame.color.cols, frame.color.rows,
                                                    btrf::ros::isRectifiedTopic(o_.rgb_topic));
      if (frame.depth.size() != frame.color.size()) {
        std::ostringstream m;
        m << "colour is " << frame.color.cols << "x" << frame.color.rows << " but depth " << frame.depth.cols << "x"
          << frame.depth.rows << " (depth must be registered to colour)";
        throw Error(m.str());
      }
      if (out_->frames.empty()) out_->camera = frame.camera;
      else if (!sameIntrinsics(frame.camera, out_->camera))
        throw Error("camera_info changed during the bag (one camera model per model file)");
      frame.validate();
    } catch (const std::exception& e) {
      ++s_->bad_image;
      if (s_->first_bad_image.empty()) s_->first_bad_image = e.what();
      keyframes_.reset();  // the next good image becomes the keyframe reference
      return;
    }
    if (s_->depth_frame_note.empty() && !depth->frame_id.empty() && depth->frame_id != p.color.frame_id)
      s_->depth_frame_note = "depth frame_id '" + depth->frame_id + "' differs from colour '" + p.color.frame_id +
                             "': the depth must be registered to the colour camera (depth_registered)";
    frame.name = flatName(p.index);
    frame.has_pose = true;
    frame.world_from_camera = *pose;
    out_->frames.push_back(std::move(frame));
    out_->image_index.push_back(p.index);
    out_->stamps.push_back(p.color.stamp.toSec());
    out_->camera_frame = camera_frame;
    ++s_->keyframes;
  }

  static std::string flatName(int64_t index) {
    char buffer[32];
    std::snprintf(buffer, sizeof(buffer), "frame-%06lld", static_cast<long long>(index));
    return buffer;
  }

  const BagReaderOptions& o_;
  const BagTf& tf_;
  BagReadSummary* s_;
  BagFrames* out_;
  KeyframeSelector keyframes_;
  sensor_msgs::CameraInfo::ConstPtr info_;
  std::deque<ImageMsg> depths_;
  std::deque<Pending> pending_;
};

}  // namespace

BagFrames readBagFrames(const std::string& path, const BagReaderOptions& options, BagReadSummary* summary,
                        const BagProgress& progress) {
  options.validate();
  BagReadSummary local;
  BagReadSummary* s = summary ? summary : &local;
  *s = BagReadSummary{};
  rosbag::Bag bag;
  try {
    bag.open(path, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    throw Error("cannot open bag " + path + ": " + e.what());
  }
  BagFrames out;
  try {
    const BagTf tf(bag);
    if (tf.transforms() == 0) throw Error(path + " holds no /tf or /tf_static messages: the poses come from tf");
    {
      rosbag::View topics(bag);
      std::vector<std::string> have;
      for (const rosbag::ConnectionInfo* c : topics.getConnections()) have.push_back(c->topic);
      for (const std::string& t : {options.rgb_topic, options.depth_topic, options.info_topic})
        if (std::find(have.begin(), have.end(), t) == have.end()) {
          std::string list;
          for (const std::string& h : have) list += " " + h;
          throw Error(path + " has no topic " + t + " (topics:" + list + ")");
        }
    }
    Reader reader(options, tf, s, &out);
    rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{options.rgb_topic, options.depth_topic,
                                                                       options.info_topic}));
    const double total = std::max<double>(1.0, view.size());
    int64_t read = 0;
    for (const rosbag::MessageInstance& m : view) {
      ++read;
      if (progress && read % 64 == 0) progress(read / total, *s);
      const std::string& topic = m.getTopic();
      if (topic == options.info_topic) {
        if (sensor_msgs::CameraInfo::ConstPtr info = m.instantiate<sensor_msgs::CameraInfo>()) reader.onInfo(info);
      } else if (std::optional<ImageMsg> image = imageOf(m)) {
        if (topic == options.depth_topic) reader.onDepth(std::move(*image));
        else reader.onColor(std::move(*image), m.getTime());
      }
      if (reader.full()) break;
    }
    reader.finish();
    if (progress) progress(1.0, *s);
  } catch (const rosbag::BagException& e) {
    throw Error("cannot read bag " + path + ": " + e.what());
  }
  if (out.frames.empty())
    throw Error("no keyframe in " + path + " (map frame '" + options.map_frame + "'):\n" + s->text());
  return out;
}

void writeBagDataset(const BagFrames& frames, const std::string& dir, bool replace) {
  namespace fs = std::filesystem;
  std::string target = dir;
  while (target.size() > 1 && target.back() == '/') target.pop_back();
  if (fs::exists(target) && !replace) throw Error(target + " exists; pass --force to replace it");
  const std::string partial = target + ".partial";
  std::error_code ec;
  fs::remove_all(partial, ec);
  createFolder(partial);
  writeFlatIntrinsics(partial, frames.camera);
  std::string stamps;
  char line[96];
  for (size_t i = 0; i < frames.frames.size(); ++i) {
    writeFlatFrame(partial, static_cast<int>(frames.image_index[i]), frames.frames[i]);
    std::snprintf(line, sizeof(line), "%s %.9f\n", flatFrameStem(static_cast<int>(frames.image_index[i])).c_str(),
                  frames.stamps[i]);
    stamps += line;
  }
  writeTextFile(partial + "/timestamps.txt", stamps);
  if (fs::exists(target)) {
    const std::string old = target + ".old";
    fs::remove_all(old, ec);
    fs::rename(target, old, ec);
    if (ec) throw Error("cannot move the old " + target + " aside: " + ec.message() + " (the new folder is " + partial + ")");
    fs::rename(partial, target, ec);
    if (ec) throw Error("cannot rename " + partial + " to " + target + ": " + ec.message() + " (the old one is " + old + ")");
    fs::remove_all(old, ec);
  } else {
    fs::rename(partial, target, ec);
    if (ec) throw Error("cannot rename " + partial + " to " + target + ": " + ec.message());
  }
}

}  // namespace bag
}  // namespace btrf
