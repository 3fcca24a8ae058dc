#include "btrf/dataset/colmap.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>

#include <Eigen/Geometry>

#include "readers.h"

namespace btrf {

using namespace dataset_detail;

namespace {

// Camera ids, sizes and image camera ids: integers within int (a cast beyond it is undefined behaviour).
int parseInt(const std::string& token, const std::string& path, int line) {
  const double v = parseNumber(token, path, line);
  if (!(v >= std::numeric_limits<int>::min() && v <= std::numeric_limits<int>::max()) || v != std::floor(v))
    throw lineError(path, line,
                    "not an integer from " + std::to_string(std::numeric_limits<int>::min()) + " to " +
                        std::to_string(std::numeric_limits<int>::max()) + ": " + token);
  return static_cast<int>(v);
}

int64_t parseId(const std::string& token, const std::string& path, int line) {
  const double v = parseNumber(token, path, line);
  if (!(std::fabs(v) < 9.0e15) || v != std::floor(v)) throw lineError(path, line, "not an integer: " + token);
  return static_cast<int64_t>(v);
}

double parseFinite(const std::string& token, const std::string& path, int line) {
  const double v = parseNumber(token, path, line);
  if (!std::isfinite(v)) throw lineError(path, line, "non-finite value " + token);
  return v;
}

void readCameras(const std::string& path, SfmModel* model) {
  const std::vector<std::string> lines = readLines(path);
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::vector<std::string> tok = splitTokens(stripComment(lines[i]));
    if (tok.empty()) continue;
    if (tok.size() < 4) throw lineError(path, line, "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]");
    const int id = parseInt(tok[0], path, line);
    const std::string& name = tok[1];
    SfmCamera c;
    c.pinhole.width = parseInt(tok[2], path, line);
    c.pinhole.height = parseInt(tok[3], path, line);
    std::vector<double> p;
    for (size_t k = 4; k < tok.size(); ++k) p.push_back(parseFinite(tok[k], path, line));
    auto need = [&](size_t n) {
      if (p.size() != n)
        throw lineError(path, line,
                        name + " takes " + std::to_string(n) + " parameters, found " + std::to_string(p.size()));
    };
    if (name == "SIMPLE_PINHOLE") {
      need(3);
      c.pinhole.fx = c.pinhole.fy = p[0];
      c.pinhole.cx = p[1];
      c.pinhole.cy = p[2];
    } else if (name == "PINHOLE") {
      need(4);
      c.pinhole.fx = p[0];
      c.pinhole.fy = p[1];
      c.pinhole.cx = p[2];
      c.pinhole.cy = p[3];
    } else if (name == "SIMPLE_RADIAL") {
      need(4);
      c.pinhole.fx = c.pinhole.fy = p[0];
      c.pinhole.cx = p[1];
      c.pinhole.cy = p[2];
      c.k1 = p[3];
    } else if (name == "RADIAL") {
      need(5);
      c.pinhole.fx = c.pinhole.fy = p[0];
      c.pinhole.cx = p[1];
      c.pinhole.cy = p[2];
      c.k1 = p[3];
      c.k2 = p[4];
    } else {
      throw lineError(path, line,
                      "camera model " + name + " is not supported (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL)");
    }
    try {
      c.pinhole.validate();
    } catch (const Error& e) {
      throw lineError(path, line, e.what());
    }
    if (!model->cameras.emplace(id, c).second) throw lineError(path, line, "duplicate camera id " + tok[0]);
  }
}

void readImages(const std::string& path, SfmModel* model) {
  const std::vector<std::string> lines = readLines(path);
  size_t i = 0;
  while (i < lines.size()) {
    const int line = static_cast<int>(i) + 1;
    const std::string header = stripComment(lines[i]);
    ++i;
    if (header.empty()) continue;  // comments and blank lines between images
    const std::vector<std::string> tok = splitTokens(header);
    if (tok.size() != 10) throw lineError(path, line, "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
    SfmImage im;
    const Eigen::Quaterniond q(parseFinite(tok[1], path, line), parseFinite(tok[2], path, line),
                               parseFinite(tok[3], path, line), parseFinite(tok[4], path, line));
    if (std::fabs(q.norm() - 1.0) > 1e-3) throw lineError(path, line, "quaternion is not of unit norm");
    im.camera_from_world.linear() = q.normalized().toRotationMatrix();
    im.camera_from_world.translation() = Eigen::Vector3d(
        parseFinite(tok[5], path, line), parseFinite(tok[6], path, line), parseFinite(tok[7], path, line));
    im.camera = parseInt(tok[8], path, line);
    if (!model->cameras.count(im.camera)) throw lineError(path, line, "unknown camera id " + tok[8]);
    im.name = tok[9];
    // The points line follows (it may be empty).
    if (i < lines.size()) {
      const int pline = static_cast<int>(i) + 1;
      const std::vector<std::string> pt = splitTokens(lines[i]);
      ++i;
      if (pt.size() % 3 != 0) throw lineError(path, pline, "expected triples X Y POINT3D_ID");
      for (size_t k = 0; k < pt.size(); k += 3) {
        im.keypoints.emplace_back(parseFinite(pt[k], path, pline), parseFinite(pt[k + 1], path, pline));
        im.point_ids.push_back(parseId(pt[k + 2], path, pline));
      }
    }
    model->images.push_back(std::move(im));
  }
}

void readPoints(const std::string& path, SfmModel* model) {
  const std::vector<std::string> lines = readLines(path);
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::vector<std::string> tok = splitTokens(stripComment(lines[i]));
    if (tok.empty()) continue;
    if (tok.size() < 8 || (tok.size() - 8) % 2 != 0)
      throw lineError(path, line, "expected POINT3D_ID X Y Z R G B ERROR TRACK[] (IMAGE_ID POINT2D_IDX pairs)");
    const int64_t id = parseId(tok[0], path, line);
    const Eigen::Vector3d xyz(parseFinite(tok[1], path, line), parseFinite(tok[2], path, line),
                              parseFinite(tok[3], path, line));
    if (!model->points.emplace(id, xyz).second) throw lineError(path, line, "duplicate point id " + tok[0]);
  }
}

}  // namespace

Eigen::Vector2d SfmCamera::distort(const Eigen::Vector2d& u) const {
  const double x = (u.x() - pinhole.cx) / pinhole.fx, y = (u.y() - pinhole.cy) / pinhole.fy;
  const double r2 = x * x + y * y, s = 1.0 + k1 * r2 + k2 * r2 * r2;
  return {pinhole.fx * x * s + pinhole.cx, pinhole.fy * y * s + pinhole.cy};
}

Eigen::Vector2d SfmCamera::undistort(const Eigen::Vector2d& d) const {
  if (!hasDistortion()) return d;
  const double xd = (d.x() - pinhole.cx) / pinhole.fx, yd = (d.y() - pinhole.cy) / pinhole.fy;
  double x = xd, y = yd;
  for (int it = 0; it < 50; ++it) {
    const double r2 = x * x + y * y, s = 1.0 + k1 * r2 + k2 * r2 * r2;
    const double nx = xd / s, ny = yd / s;
    const bool done = std::fabs(nx - x) < 1e-12 && std::fabs(ny - y) < 1e-12;
    x = nx;
    y = ny;
    if (done) break;
  }
  return {pinhole.fx * x + pinhole.cx, pinhole.fy * y + pinhole.cy};
}

const SfmCamera& SfmModel::camera(const SfmImage& image) const {
  const auto it = cameras.find(image.camera);
  if (it == cameras.end()) throw Error("SfM image " + image.name + " has an unknown camera");
  return it->second;
}

SfmModel readColmapText(const std::string& dir) {
  if (!isDirectory(dir)) throw Error("COLMAP model folder not found: " + dir);
  SfmModel model;
  readCameras(dir + "/cameras.txt", &model);
  readImages(dir + "/images.txt", &model);
  readPoints(dir + "/points3D.txt", &model);
  for (const SfmImage& im : model.images)
    for (int64_t id : im.point_ids)
      if (id >= 0 && !model.points.count(id))
        throw Error(dir + "/images.txt: image " + im.name + " observes point " + std::to_string(id) +
                    " that points3D.txt lacks");
  return model;
}

void writeColmapText(const SfmModel& model, const std::string& dir) {
  fs::create_directories(dir);
  auto open = [&](const std::string& name) {
    std::ofstream out(dir + "/" + name);
    if (!out) throw Error("cannot write " + dir + "/" + name);
    out << std::setprecision(17);
    return out;
  };
  {
    std::ofstream out = open("cameras.txt");
    out << "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
    for (const auto& [id, c] : model.cameras) {
      const CameraModel& p = c.pinhole;
      if (c.hasDistortion())
        out << id << " RADIAL " << p.width << ' ' << p.height << ' ' << p.fx << ' ' << p.cx << ' ' << p.cy << ' '
            << c.k1 << ' ' << c.k2 << '\n';
      else
        out << id << " PINHOLE " << p.width << ' ' << p.height << ' ' << p.fx << ' ' << p.fy << ' ' << p.cx << ' '
            << p.cy << '\n';
    }
    if (!out) throw Error("cannot write " + dir + "/cameras.txt");
  }
  std::map<int64_t, std::vector<std::pair<size_t, size_t>>> tracks;
  {
    std::ofstream out = open("images.txt");
    out << "# Image list with two lines of data per image:\n"
           "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
    for (size_t i = 0; i < model.images.size(); ++i) {
      const SfmImage& im = model.images[i];
      const Eigen::Quaterniond q(im.camera_from_world.linear());
      const Eigen::Vector3d& t = im.camera_from_world.translation();
      out << i + 1 << ' ' << q.w() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << ' ' << t.x() << ' ' << t.y()
          << ' ' << t.z() << ' ' << im.camera << ' ' << im.name << '\n';
      for (size_t k = 0; k < im.keypoints.size(); ++k) {
        out << (k ? " " : "") << im.keypoints[k].x() << ' ' << im.keypoints[k].y() << ' ' << im.point_ids[k];
        if (im.point_ids[k] >= 0) tracks[im.point_ids[k]].push_back({i + 1, k});
      }
      out << '\n';
    }
    if (!out) throw Error("cannot write " + dir + "/images.txt");
  }
  std::ofstream out = open("points3D.txt");
  out << "# 3D point list with one line of data per point:\n"
         "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
  std::map<int64_t, Eigen::Vector3d> sorted(model.points.begin(), model.points.end());
  for (const auto& [id, p] : sorted) {
    out << id << ' ' << p.x() << ' ' << p.y() << ' ' << p.z() << " 128 128 128 0";
    for (const auto& [image, k] : tracks[id]) out << ' ' << image << ' ' << k;
    out << '\n';
  }
  if (!out) throw Error("cannot write " + dir + "/points3D.txt");
}

std::vector<SfmObservation> projectObservations(const SfmModel& model, const SfmImage& image) {
  const SfmCamera& cam = model.camera(image);
  std::vector<SfmObservation> out;
  for (int64_t id : image.point_ids) {
    if (id < 0) continue;
    const auto it = model.points.find(id);
    if (it == model.points.end()) continue;
    const Eigen::Vector3d c = image.camera_from_world * it->second;
    if (!(c.z() > 0)) continue;
    out.push_back({cam.pinhole.project(c), it->second});
  }
  return out;
}

}  // namespace btrf
