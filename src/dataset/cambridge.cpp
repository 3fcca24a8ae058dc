#include "btrf/dataset/cambridge.h"

#include <opencv2/imgcodecs.hpp>

#include <filesystem>

#include <cmath>

#include <Eigen/Geometry>

#include "readers.h"

namespace btrf {

using namespace dataset_detail;

namespace {

double finite(const std::string& token, const std::string& path, int line) {
  const double v = parseNumber(token, path, line);
  if (!std::isfinite(v)) throw lineError(path, line, "non-finite value " + token);
  return v;
}

long count(const std::string& token, const std::string& path, int line) {
  const double v = parseNumber(token, path, line);
  if (!(v >= 0 && v < 1e9) || v != std::floor(v)) throw lineError(path, line, "not a count: " + token);
  return static_cast<long>(v);
}

Eigen::Matrix3d rotationFromWxyz(double w, double x, double y, double z, const std::string& path, int line) {
  const Eigen::Quaterniond q(w, x, y, z);
  if (!(std::fabs(q.norm() - 1.0) < 1e-2)) throw lineError(path, line, "quaternion is not of unit norm");
  return q.normalized().toRotationMatrix();
}

}  // namespace

std::vector<CambridgeFrame> readCambridgeSplit(const std::string& path) {
  const std::vector<std::string> lines = readLines(path);
  if (lines.empty() || lines[0].rfind("Visual Landmark Dataset", 0) != 0)
    throw lineError(path, 1, "expected the header \"Visual Landmark Dataset V1\"");
  std::vector<CambridgeFrame> frames;
  for (size_t i = 2; i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::vector<std::string> tok = splitTokens(lines[i]);
    if (tok.empty()) continue;
    if (tok.size() != 8) throw lineError(path, line, "expected ImageFile X Y Z W P Q R");
    CambridgeFrame f;
    f.name = tok[0];
    double v[7];
    for (int k = 0; k < 7; ++k) v[k] = finite(tok[k + 1], path, line);
    const Eigen::Matrix3d camera_from_world = rotationFromWxyz(v[3], v[4], v[5], v[6], path, line);
    f.world_from_camera.topLeftCorner<3, 3>() = camera_from_world.transpose();
    f.world_from_camera.topRightCorner<3, 1>() = Eigen::Vector3d(v[0], v[1], v[2]);
    frames.push_back(f);
  }
  return frames;
}

namespace {

// One NVM camera line: "<file> <focal> <qw qx qy qz> <centre x y z> <k> 0", the image of camera c.
void readNvmCamera(const std::vector<std::string>& tok, const std::string& path, int line, int width, int height,
                   long c, SfmModel* model) {
  if (tok.size() != 11) throw lineError(path, line, "expected <file> <focal> <qw qx qy qz> <cx cy cz> <k> 0");
  SfmCamera cam;
  cam.pinhole.fx = cam.pinhole.fy = finite(tok[1], path, line);
  cam.pinhole.cx = width / 2.0;
  cam.pinhole.cy = height / 2.0;
  cam.pinhole.width = width;
  cam.pinhole.height = height;
  try {
    cam.pinhole.validate();
  } catch (const Error& e) {
    throw lineError(path, line, e.what());
  }
  const Eigen::Matrix3d r = rotationFromWxyz(finite(tok[2], path, line), finite(tok[3], path, line),
                                             finite(tok[4], path, line), finite(tok[5], path, line), path, line);
  const Eigen::Vector3d centre(finite(tok[6], path, line), finite(tok[7], path, line), finite(tok[8], path, line));
  finite(tok[9], path, line);
  SfmImage im;
  im.name = tok[0];
  im.camera = static_cast<int>(c);
  im.camera_from_world.linear() = r;
  im.camera_from_world.translation() = -r * centre;
  model->cameras[static_cast<int>(c)] = cam;
  model->images.push_back(im);
}

// One NVM point line: "<x y z> <r g b> <n> (<image> <feature> <x> <y>)*", the measurements relative to the
// image centre.
void readNvmPoint(const std::vector<std::string>& tok, const std::string& path, int line, int width, int height,
                  long p, SfmModel* model) {
  if (tok.size() < 7) throw lineError(path, line, "expected <x y z> <r g b> <n> <measurements>");
  const long n = count(tok[6], path, line);
  if (tok.size() != 7 + 4 * static_cast<size_t>(n))
    throw lineError(path, line,
                    "the point has " + std::to_string(n) + " measurements but " + std::to_string(tok.size() - 7) +
                        " values follow (4 per measurement)");
  model->points[p] = Eigen::Vector3d(finite(tok[0], path, line), finite(tok[1], path, line), finite(tok[2], path, line));
  const long n_cameras = static_cast<long>(model->images.size());
  for (long m = 0; m < n; ++m) {
    const long image = count(tok[7 + 4 * m], path, line);
    if (image >= n_cameras)
      throw lineError(
          path, line,
          "measurement of camera " + std::to_string(image) + " but the model has " + std::to_string(n_cameras));
    SfmImage& im = model->images[image];
    im.keypoints.emplace_back(finite(tok[9 + 4 * m], path, line) + width / 2.0,
                              finite(tok[10 + 4 * m], path, line) + height / 2.0);
    im.point_ids.push_back(p);
  }
}

}  // namespace

SfmModel readNvm(const std::string& path, int width, int height) {
  const std::vector<std::string> lines = readLines(path);
  size_t i = 0;
  auto next = [&]() -> std::vector<std::string> {  // the next non-blank line's tokens, or empty at the end
    while (i < lines.size()) {
      std::vector<std::string> tok = splitTokens(lines[i++]);
      if (!tok.empty()) return tok;
    }
    return {};
  };
  std::vector<std::string> tok = next();
  if (tok.empty() || tok[0] != "NVM_V3") throw lineError(path, static_cast<int>(i), "expected the header NVM_V3");
  tok = next();
  if (tok.size() != 1) throw lineError(path, static_cast<int>(i), "expected the number of cameras");
  const long n_cameras = count(tok[0], path, static_cast<int>(i));
  SfmModel model;
  for (long c = 0; c < n_cameras; ++c) {
    tok = next();
    readNvmCamera(tok, path, static_cast<int>(i), width, height, c, &model);
  }
  tok = next();
  if (tok.empty()) return model;  // no points section
  if (tok.size() != 1) throw lineError(path, static_cast<int>(i), "expected the number of points");
  const long n_points = count(tok[0], path, static_cast<int>(i));
  for (long p = 0; p < n_points; ++p) {
    tok = next();
    readNvmPoint(tok, path, static_cast<int>(i), width, height, p, &model);
  }
  return model;
}

namespace {

// The frames of a dataset_*.txt as colour images with poses (no depth), appended to *d.
void appendCambridgeFrames(const std::string& dir, const std::string& split_path, Dataset* d) {
  for (const CambridgeFrame& f : readCambridgeSplit(split_path)) {
    FrameRecord r;
    r.name = f.name;
    r.color_path = dir + "/" + f.name;
    r.has_pose = true;
    r.world_from_camera = f.world_from_camera;
    d->frames.push_back(r);
  }
}

}  // namespace

Dataset openCambridge(const std::string& dir, const std::string& split, const CameraModel& camera) {
  if (split != "train" && split != "test") throw Error("Cambridge split must be train or test (got " + split + ")");
  camera.validate();
  Dataset d;
  d.root = dir;
  d.format = DatasetFormat::Flat;
  d.camera = camera;
  appendCambridgeFrames(dir, dir + "/dataset_" + split + ".txt", &d);
  return d;
}

Dataset openCambridgeFolder(const std::string& dir, const DatasetOptions& options) {
  std::vector<std::string> splits = {dir + "/dataset_train.txt", dir + "/dataset_test.txt"};
  if (!options.split_file.empty()) {
    const std::filesystem::path given(options.split_file);
    splits = {given.is_absolute() || std::filesystem::exists(given) ? given.string() : dir + "/" + given.string()};
  }
  Dataset d;
  d.root = dir;
  d.format = DatasetFormat::Cambridge;
  for (const std::string& split : splits) appendCambridgeFrames(dir, split, &d);
  if (d.frames.empty()) throw Error(dir + ": the Cambridge split lists no frame");
  if (!options.intrinsics.fx)
    throw Error(dir + ": Cambridge Landmarks split files carry no intrinsics: give fx (--fx)");
  const cv::Mat first = cv::imread(d.frames.front().color_path, cv::IMREAD_COLOR);
  if (first.empty()) throw Error("cannot read " + d.frames.front().color_path);
  d.camera.width = first.cols;
  d.camera.height = first.rows;
  d.camera.fx = *options.intrinsics.fx;
  d.camera.fy = options.intrinsics.fy.value_or(d.camera.fx);
  d.camera.cx = options.intrinsics.cx.value_or(first.cols / 2.0);
  d.camera.cy = options.intrinsics.cy.value_or(first.rows / 2.0);
  try {
    d.camera.validate();
  } catch (const Error& e) {
    throw Error("dataset " + dir + ": " + e.what());
  }
  return d;
}

SfmModel openNvm(const std::string& nvm_path, const std::string& images_dir) {
  const auto resolve = [&](const std::string& name) {
    std::filesystem::path p = std::filesystem::path(images_dir) / name;
    if (!std::filesystem::exists(p) && p.extension() == ".jpg") p.replace_extension(".png");
    return p;
  };
  const SfmModel names = readNvm(nvm_path, 1, 1);  // the size only shifts the keypoints: read again below
  if (names.images.empty()) throw Error(nvm_path + ": no camera");
  const std::string first = resolve(names.images.front().name).string();
  const cv::Mat image = cv::imread(first, cv::IMREAD_COLOR);
  if (image.empty()) throw Error("cannot read the first NVM image " + first);
  SfmModel model = readNvm(nvm_path, image.cols, image.rows);
  for (SfmImage& im : model.images) im.name = std::filesystem::relative(resolve(im.name), images_dir).string();
  return model;
}

}  // namespace btrf
