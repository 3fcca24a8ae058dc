// The synthetic RGB-D scene: an analytic ray caster over a furnished box room (see synthetic.h).
//
// Room: x in [-3, 3], y in [-2.5, 2.5], z in [0, 3] (z up). Surfaces and their textures:
//  - floor: 0.6 m tiles in a two-colour checkerboard, every tile with the same marble pattern (repeated
//    texture), and a colourful multi-octave rug near the centre (strong texture);
//  - west (x = -3) and east (x = +3) walls: the same poster of random rectangles on both (ambiguity);
//    the east wall also has a unique poster of colour blobs; lightly textured paint around them;
//  - south wall (y = -2.5): multi-octave colour wallpaper with blobs (strong texture);
//  - north wall (y = +2.5): plain, almost uniform paint with a plain door (texture-poor);
//  - ceiling: almost uniform white with two light panels; a dark skirting board on every wall;
//  - objects (positions jittered by the seed): a wooden sideboard under the west poster with a small
//    blob-painted box on it, a plain cabinet against the south wall, a checkered crate by the east wall,
//    a striped pedestal with a colourful sphere near the centre, a segmented ball in the north-east corner.
// Shading: lambert from two point lights below the ceiling plus ambient; it depends on the surface point
// and normal only, never on the camera, so a surface point has the same colour in every frame.
// Camera: loops around the room centre (0.75-1.25 m from the walls at the loop's ends, more in between),
// at height 1.25-1.75 m, looking roughly at the centre. A loop lasts an odd number of split blocks, so the
// test blocks of one loop lie beside the training blocks of the next one, a few cm and degrees away.
#include "btrf/synthetic/synthetic.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#include "btrf/dataset/flat_writer.h"
#include "btrf/error.h"
#include "btrf/util/seed.h"

namespace btrf {
namespace {

using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kRoomLo[3] = {-3.0, -2.5, 0.0};
constexpr double kRoomHi[3] = {3.0, 2.5, 3.0};
constexpr double kMaxDepth = 6.0;      // sensor range, metres along the optical axis
constexpr double kGrazingCos = 0.08;   // depth is invalid below this |cos| of the incidence angle
constexpr double kLoopTarget = 100.0;  // wanted frames per trajectory loop, before rounding to the split
constexpr double kSkirting = 0.1;      // skirting board height, m
constexpr double kPosterW = 1.4, kPosterH = 1.0, kPosterTop = 2.05;

enum Material : int {
  kFloor,
  kWallWest,
  kWallEast,
  kWallSouth,
  kWallNorth,
  kCeiling,
  kWood,
  kCabinet,
  kBlobs,
  kChecker,
  kStripes,
  kMarble,
  kBall
};

struct Box {
  Vector3d lo, hi;
  int material;
};
struct Sphere {
  Vector3d centre;
  double radius;
  int material;
};
struct Cylinder {
  double x, y, radius, z0, z1;
  int material;
};  // vertical axis
struct Rect {
  double u0, v0, u1, v1;
  Vector3d colour;
};
struct Hit {
  double t;
  Vector3d normal;
  int material;
};

// Hash of the lattice point (x, y, z) under salt, uniform in [0, 1).
inline double latticeHash(int64_t x, int64_t y, int64_t z, uint64_t salt) {
  const uint64_t h =
      mixSeed(salt + static_cast<uint64_t>(x) * kGoldenGamma + static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full +
              static_cast<uint64_t>(z) * 0x165667B19E3779F9ull);
  return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);
}

// Hermite smoothstep of a fraction in [0, 1].
inline double smooth(double f) {
  return f * f * (3.0 - 2.0 * f);
}
inline double lerp(double a, double b, double t) {
  return a + (b - a) * t;
}
inline double clamp01(double v) {
  return std::min(1.0, std::max(0.0, v));
}
inline double frac(double v) {
  return v - std::floor(v);
}

// 2-D value noise in [0, 1], smooth, lattice spacing 1.
double valueNoise2(double x, double y, uint64_t salt) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  const double sx = smooth(x - fx), sy = smooth(y - fy);
  const double a = lerp(latticeHash(ix, iy, 0, salt), latticeHash(ix + 1, iy, 0, salt), sx);
  const double b = lerp(latticeHash(ix, iy + 1, 0, salt), latticeHash(ix + 1, iy + 1, 0, salt), sx);
  return lerp(a, b, sy);
}

// 3-D value noise in [0, 1], smooth, lattice spacing 1.
double valueNoise3(double x, double y, double z, uint64_t salt) {
  const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const auto ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy), iz = static_cast<int64_t>(fz);
  const double sx = smooth(x - fx), sy = smooth(y - fy), sz = smooth(z - fz);
  double layer[2];
  for (int k = 0; k < 2; ++k) {
    const double a = lerp(latticeHash(ix, iy, iz + k, salt), latticeHash(ix + 1, iy, iz + k, salt), sx);
    const double b = lerp(latticeHash(ix, iy + 1, iz + k, salt), latticeHash(ix + 1, iy + 1, iz + k, salt), sx);
    layer[k] = lerp(a, b, sy);
  }
  return lerp(layer[0], layer[1], sz);
}

// Multi-octave 2-D value noise in [0, 1] (mean 0.5), octave frequencies doubling.
double fbm2(double x, double y, int octaves, uint64_t salt) {
  double sum = 0.0, norm = 0.0, amp = 1.0;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * valueNoise2(x, y, salt + 977 * o);
    norm += amp;
    amp *= 0.5;
    x = 2.03 * x + 17.1;
    y = 2.03 * y + 5.3;
  }
  return sum / norm;
}

// Multi-octave 3-D value noise in [0, 1] (mean 0.5).
double fbm3(const Vector3d& p, int octaves, uint64_t salt) {
  double sum = 0.0, norm = 0.0, amp = 1.0;
  Vector3d q = p;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * valueNoise3(q.x(), q.y(), q.z(), salt + 977 * o);
    norm += amp;
    amp *= 0.5;
    q = 2.03 * q + Vector3d(17.1, 5.3, 11.7);
  }
  return sum / norm;
}

// Three values in [0, 1) from one 64-bit lattice hash: the corner value of colour noise.
inline Vector3d latticeColour(int64_t x, int64_t y, int64_t z, uint64_t salt) {
  const uint64_t h =
      mixSeed(salt + static_cast<uint64_t>(x) * kGoldenGamma + static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full +
              static_cast<uint64_t>(z) * 0x165667B19E3779F9ull);
  constexpr double kScale = 1.0 / 2097152.0;  // 2^-21
  return Vector3d((h & 0x1FFFFF) * kScale, ((h >> 21) & 0x1FFFFF) * kScale, (h >> 43) * kScale);
}

// Colour (three-channel) value noise in [0, 1]^3 over a 2-D or 3-D lattice of spacing 1 (z = 0: 2-D).
Vector3d colourNoise(double x, double y, double z, bool three_d, uint64_t salt) {
  const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const auto ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy), iz = static_cast<int64_t>(fz);
  const double sx = smooth(x - fx), sy = smooth(y - fy), sz = smooth(z - fz);
  Vector3d layer[2];
  for (int k = 0; k < (three_d ? 2 : 1); ++k) {
    const Vector3d a = latticeColour(ix, iy, iz + k, salt), b = latticeColour(ix + 1, iy, iz + k, salt);
    const Vector3d c = latticeColour(ix, iy + 1, iz + k, salt), d = latticeColour(ix + 1, iy + 1, iz + k, salt);
    const Vector3d ab = a + (b - a) * sx, cd = c + (d - c) * sx;
    layer[k] = ab + (cd - ab) * sy;
  }
  return three_d ? Vector3d(layer[0] + (layer[1] - layer[0]) * sz) : layer[0];
}

// Multi-octave colour noise in [0, 1]^3 (mean 0.5 per channel); 2-D when three_d is false (z ignored).
Vector3d colourFbm(Vector3d q, int octaves, bool three_d, uint64_t salt) {
  Vector3d sum = Vector3d::Zero();
  double norm = 0.0, amp = 1.0;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * colourNoise(q.x(), q.y(), three_d ? q.z() : 0.0, three_d, salt + 977 * o);
    norm += amp;
    amp *= 0.5;
    q = 2.03 * q + Vector3d(17.1, 5.3, 11.7);
  }
  return sum / norm;
}

// Inverse normal CDF (Acklam's rational approximation, relative error about 1e-9), 0 < p < 1.
double normalQuantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549671010422128e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  if (p < 0.02425 || p > 1.0 - 0.02425) {
    const double q = std::sqrt(-2.0 * std::log(p < 0.5 ? p : 1.0 - p));
    const double x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
                     ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
    return p < 0.5 ? x : -x;
  }
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
}

// Standard normal samples, four per 64-bit draw: 16-bit quantile indices into a table of the normal CDF.
class GaussianSource {
 public:
  explicit GaussianSource(uint64_t seed) : rng_(seed) {}
  double next() {
    if (left_ == 0) {
      bits_ = rng_();
      left_ = 4;
    }
    const double v = table()[bits_ & 0xFFFF];
    bits_ >>= 16;
    --left_;
    return v;
  }

 private:
  static const std::vector<double>& table() {
    static const std::vector<double> values = [] {
      std::vector<double> t(65536);
      for (int k = 0; k < 65536; ++k) t[k] = normalQuantile((k + 0.5) / 65536.0);
      return t;
    }();
    return values;
  }
  std::mt19937_64 rng_;
  uint64_t bits_ = 0;
  int left_ = 0;
};

// fBm stretched around its mean so that it spans most of [0, 1].
inline double contrast(double n, double gain) {
  return clamp01(0.5 + gain * (n - 0.5));
}

// Exit hit of a ray from inside the room: the wall, floor or ceiling it reaches first.
Hit roomHit(const Vector3d& o, const Vector3d& d) {
  static const int kWallMaterial[3][2] = {{kWallWest, kWallEast}, {kWallSouth, kWallNorth}, {kFloor, kCeiling}};
  Hit hit{std::numeric_limits<double>::infinity(), Vector3d::Zero(), kFloor};
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0.0) continue;
    const bool positive = d[k] > 0.0;
    const double t = ((positive ? kRoomHi[k] : kRoomLo[k]) - o[k]) / d[k];
    if (t < hit.t) {
      hit.t = t;
      hit.normal = Vector3d::Zero();
      hit.normal[k] = positive ? -1.0 : 1.0;
      hit.material = kWallMaterial[k][positive ? 1 : 0];
    }
  }
  return hit;
}

// Entry hit of a ray from outside an axis-aligned box; replaces hit when nearer.
void boxHit(const Box& b, const Vector3d& o, const Vector3d& d, Hit& hit) {
  double t_near = -std::numeric_limits<double>::infinity(), t_far = std::numeric_limits<double>::infinity();
  int axis = -1;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0.0) {
      if (o[k] < b.lo[k] || o[k] > b.hi[k]) return;
      continue;
    }
    double t0 = (b.lo[k] - o[k]) / d[k], t1 = (b.hi[k] - o[k]) / d[k];
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > t_near) {
      t_near = t0;
      axis = k;
    }
    t_far = std::min(t_far, t1);
  }
  if (axis < 0 || t_near > t_far || t_near <= 1e-9 || t_near >= hit.t) return;
  hit.t = t_near;
  hit.normal = Vector3d::Zero();
  hit.normal[axis] = d[axis] > 0.0 ? -1.0 : 1.0;
  hit.material = b.material;
}

// Entry hit of a ray from outside a sphere; replaces hit when nearer.
void sphereHit(const Sphere& s, const Vector3d& o, const Vector3d& d, Hit& hit) {
  const Vector3d oc = o - s.centre;
  const double a = d.squaredNorm(), b = oc.dot(d), c = oc.squaredNorm() - s.radius * s.radius;
  const double disc = b * b - a * c;
  if (disc < 0.0) return;
  const double t = (-b - std::sqrt(disc)) / a;
  if (t <= 1e-9 || t >= hit.t) return;
  hit.t = t;
  hit.normal = (oc + t * d) / s.radius;
  hit.material = s.material;
}

// Entry hit of a ray from outside a vertical capped cylinder; replaces hit when nearer.
void cylinderHit(const Cylinder& cy, const Vector3d& o, const Vector3d& d, Hit& hit) {
  const double ox = o.x() - cy.x, oy = o.y() - cy.y;
  const double a = d.x() * d.x() + d.y() * d.y(), b = ox * d.x() + oy * d.y();
  const double c = ox * ox + oy * oy - cy.radius * cy.radius;
  const double disc = b * b - a * c;
  if (a > 0.0 && disc >= 0.0) {
    const double t = (-b - std::sqrt(disc)) / a;
    const double z = o.z() + t * d.z();
    if (t > 1e-9 && t < hit.t && z >= cy.z0 && z <= cy.z1) {
      hit.t = t;
      hit.normal = Vector3d(ox + t * d.x(), oy + t * d.y(), 0.0) / cy.radius;
      hit.material = cy.material;
    }
  }
  const bool above = o.z() > cy.z1;
  if (d.z() == 0.0 || (!above && o.z() >= cy.z0)) return;
  const double t = ((above ? cy.z1 : cy.z0) - o.z()) / d.z();
  const double px = ox + t * d.x(), py = oy + t * d.y();
  if (t <= 1e-9 || t >= hit.t || px * px + py * py > cy.radius * cy.radius) return;
  hit.t = t;
  hit.normal = Vector3d(0.0, 0.0, above ? 1.0 : -1.0);
  hit.material = cy.material;
}

// Per-frame random seed from the scene seed and the frame index.
inline uint64_t frameSeed(uint64_t seed, int i) {
  return mixSeed(mixSeed(seed) ^ mixSeed(0x5EEDull + i));
}

}  // namespace

struct SyntheticScene::Impl {
  uint64_t salt = 0;
  std::vector<Box> boxes;
  std::vector<Sphere> spheres;
  std::vector<Cylinder> cylinders;
  std::vector<Rect> poster;      // the shared poster, in poster coordinates [0, 1]^2
  double poster_west_u = 0.0;    // left edge of the poster along the west wall (u = y)
  double poster_east_u = 0.0;    // left edge of the poster along the east wall (u = -y)
  double blob_poster_u = 0.0;    // left edge of the east wall's blob poster
  double rug[4] = {0, 0, 0, 0};  // x0, y0, x1, y1
  double door_x = 0.0;           // left edge of the north wall's door
  Vector3d pedestal = Vector3d::Zero();
  std::array<Vector3d, 2> lights;
  Vector3d tile_a, tile_b, paint_west, paint_east, paint_north;
  int loop_frames = 100;
  std::array<double, 8> phase{};

  Impl(const SyntheticSceneOptions& options);
  void placeObjects(std::mt19937_64& rng);
  void makePoster(std::mt19937_64& rng);
  Hit cast(const Vector3d& o, const Vector3d& d) const;
  Vector3d radiance(const Hit& hit, const Vector3d& p) const;
  Vector3d albedo(int material, const Vector3d& p, const Vector3d& n, bool& emissive) const;
  Vector3d floorAlbedo(const Vector3d& p) const;
  Vector3d posterAlbedo(double u, double z) const;
  Vector3d blobPosterAlbedo(double u, double z) const;
  Vector3d sideWallAlbedo(const Vector3d& p, bool east) const;
  Vector3d southWallAlbedo(const Vector3d& p) const;
  Vector3d northWallAlbedo(const Vector3d& p) const;
  Vector3d ceilingAlbedo(const Vector3d& p, bool& emissive) const;
  Vector3d objectAlbedo(int material, const Vector3d& p, const Vector3d& n) const;
  Eigen::Matrix4d pose(int i) const;
};

// Draws every seed-dependent parameter of the scene.
SyntheticScene::Impl::Impl(const SyntheticSceneOptions& options) {
  std::mt19937_64 rng(mixSeed(options.seed ^ 0xB7E151628AED2A6Bull));
  salt = rng();
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto jitter = [&](double a, double b) { return a + (b - a) * unit(rng); };
  // The draws of one vector are separate statements, last component first. The arguments of a call are
  // evaluated in an unspecified order (gcc: right to left, clang: left to right): written as
  // Vector3d(jitter(..), jitter(..), jitter(..)) the scene was another one in a clang build. Last first is the
  // order gcc used, so the scenes (and every figure measured on them) are those of the gcc builds.
  auto jitter3 = [&](double ax, double bx, double ay, double by, double az, double bz) {
    const double z = jitter(az, bz);
    const double y = jitter(ay, by);
    const double x = jitter(ax, bx);
    return Vector3d(x, y, z);
  };
  auto jitter2 = [&](double ax, double bx, double ay, double by, double z) {  // z fixed
    const double y = jitter(ay, by);
    const double x = jitter(ax, bx);
    return Vector3d(x, y, z);
  };
  tile_a = jitter3(0.78, 0.86, 0.72, 0.78, 0.60, 0.66);
  tile_b = jitter3(0.50, 0.56, 0.40, 0.46, 0.32, 0.38);
  paint_west = jitter3(0.80, 0.88, 0.74, 0.80, 0.62, 0.70);
  paint_east = jitter3(0.62, 0.70, 0.74, 0.82, 0.80, 0.88);
  paint_north = jitter3(0.76, 0.80, 0.78, 0.82, 0.72, 0.76);
  lights[0] = jitter2(-1.7, -1.2, -0.4, 0.4, 2.9);
  lights[1] = jitter2(1.2, 1.7, -0.4, 0.4, 2.9);
  for (double& ph : phase) ph = jitter(0.0, 2.0 * kPi);
  makePoster(rng);
  placeObjects(rng);
  // A loop lasts the odd number of split blocks nearest kLoopTarget frames.
  const int k = std::max(0, static_cast<int>(std::lround((kLoopTarget / options.block - 1.0) / 2.0)));
  loop_frames = options.block * (2 * k + 1);
}

// The shared poster: random coloured rectangles on an off-white ground.
void SyntheticScene::Impl::makePoster(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int k = 0; k < 28; ++k) {
    Rect r;
    r.u0 = 0.9 * unit(rng);
    r.v0 = 0.9 * unit(rng);
    r.u1 = std::min(0.97, r.u0 + 0.04 + 0.3 * unit(rng));
    r.v1 = std::min(0.97, r.v0 + 0.04 + 0.3 * unit(rng));
    const double b = 0.05 + 0.9 * unit(rng);  // last component first, as in the constructor above
    const double g = 0.05 + 0.9 * unit(rng);
    r.colour = Vector3d(0.05 + 0.9 * unit(rng), g, b);
    poster.push_back(r);
  }
}

// The furniture, at seed-jittered positions that keep 0.5 m or more from the camera path.
void SyntheticScene::Impl::placeObjects(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto jitter = [&](double a, double b) { return a + (b - a) * unit(rng); };
  poster_west_u = jitter(-1.2, 0.2);
  poster_east_u = jitter(-1.0, 0.2);
  blob_poster_u = poster_east_u - jitter(1.2, 1.4);
  door_x = jitter(-2.0, -0.8);
  const double table_y = poster_west_u + jitter(-0.2, 0.3), table_h = jitter(0.72, 0.78);
  boxes.push_back({Vector3d(-2.95, table_y, 0.0), Vector3d(-2.3, table_y + 1.3, table_h), kWood});
  const double small_y = table_y + jitter(0.2, 0.8);
  boxes.push_back({Vector3d(-2.8, small_y, table_h), Vector3d(-2.45, small_y + 0.28, table_h + 0.22), kBlobs});
  const double cabinet_x = jitter(0.5, 1.5);
  boxes.push_back({Vector3d(cabinet_x, -2.498, 0.0), Vector3d(cabinet_x + 0.9, -1.95, 1.9), kCabinet});
  const double crate_y = jitter(-1.6, -1.0), crate_h = jitter(0.45, 0.55);
  boxes.push_back({Vector3d(2.35, crate_y, 0.0), Vector3d(2.85, crate_y + 0.5, crate_h), kChecker});
  const double side = unit(rng) < 0.5 ? -1.0 : 1.0;  // off the centre, so it does not fill every view
  {  // last component first, as in the constructor above
    const double z = jitter(0.8, 0.9);
    const double y = jitter(-0.3, 0.3);
    pedestal = Vector3d(side * jitter(0.3, 0.55), y, z);
  }
  cylinders.push_back({pedestal.x(), pedestal.y(), 0.17, 0.0, pedestal.z(), kStripes});
  spheres.push_back({pedestal + Vector3d(0.0, 0.0, 0.2), 0.2, kMarble});
  const double ball_y = jitter(1.75, 1.95);
  spheres.push_back({Vector3d(jitter(2.1, 2.3), ball_y, 0.25), 0.25, kBall});
  const double rug_x = jitter(-0.3, 0.3), rug_y = jitter(-0.2, 0.2);
  rug[0] = rug_x - 1.2;
  rug[1] = rug_y - 0.8;
  rug[2] = rug_x + 1.2;
  rug[3] = rug_y + 0.8;
}

// Nearest surface hit by the ray o + t d (t > 0); the room always gives one.
Hit SyntheticScene::Impl::cast(const Vector3d& o, const Vector3d& d) const {
  Hit hit = roomHit(o, d);
  for (const Box& b : boxes) boxHit(b, o, d, hit);
  for (const Sphere& s : spheres) sphereHit(s, o, d, hit);
  for (const Cylinder& c : cylinders) cylinderHit(c, o, d, hit);
  return hit;
}

// View-independent colour (RGB in [0, 1]) of surface point p: albedo times lambert shading.
Vector3d SyntheticScene::Impl::radiance(const Hit& hit, const Vector3d& p) const {
  bool emissive = false;
  const Vector3d a = albedo(hit.material, p, hit.normal, emissive);
  if (emissive) return a;
  double shade = 0.45;
  for (const Vector3d& light : lights) {
    const Vector3d to_light = light - p;
    const double d2 = to_light.squaredNorm();
    const double cosine = std::max(0.0, hit.normal.dot(to_light) / std::sqrt(d2));
    shade += 0.3 * cosine * 4.0 / (1.0 + 0.35 * d2);
  }
  return (a * std::min(shade, 1.15)).cwiseMax(0.0).cwiseMin(1.0);
}

// Albedo of surface point p of a material; emissive is set for light panels.
Vector3d SyntheticScene::Impl::albedo(int material, const Vector3d& p, const Vector3d& n, bool& emissive) const {
  switch (material) {
    case kFloor:
      return floorAlbedo(p);
    case kWallWest:
      return sideWallAlbedo(p, false);
    case kWallEast:
      return sideWallAlbedo(p, true);
    case kWallSouth:
      return southWallAlbedo(p);
    case kWallNorth:
      return northWallAlbedo(p);
    case kCeiling:
      return ceilingAlbedo(p, emissive);
    default:
      return objectAlbedo(material, p, n);
  }
}

// Tiled floor (identical marble in every tile: repeated texture) with a colourful rug.
Vector3d SyntheticScene::Impl::floorAlbedo(const Vector3d& p) const {
  if (p.x() > rug[0] && p.x() < rug[2] && p.y() > rug[1] && p.y() < rug[3]) {
    const double bx = std::min(p.x() - rug[0], rug[2] - p.x()), by = std::min(p.y() - rug[1], rug[3] - p.y());
    if (std::min(bx, by) < 0.12) {
      return Vector3d(0.45, 0.08, 0.1) * (0.8 + 0.4 * fbm2(p.x() * 9, p.y() * 9, 2, salt + 1));
    }
    const Vector3d n = colourFbm(Vector3d(p.x() * 2.5, p.y() * 2.5, 0.0), 4, false, salt + 2);
    return Vector3d(contrast(n[0], 2.6), contrast(n[1], 2.6) * 0.8, contrast(n[2], 2.4));
  }
  const double tu = p.x() / 0.6 + 100.0, tv = p.y() / 0.6 + 100.0;
  const double fu = frac(tu), fv = frac(tv);
  if (fu < 0.02 || fu > 0.98 || fv < 0.02 || fv > 0.98) return Vector3d(0.33, 0.32, 0.3);
  const bool dark = ((static_cast<int>(std::floor(tu)) + static_cast<int>(std::floor(tv))) & 1) != 0;
  const double marble = fbm2(fu * 4.0, fv * 4.0, 3, salt + 5);  // same in every tile
  return (dark ? tile_b : tile_a) * (0.7 + 0.6 * marble);
}

// The shared poster at wall coordinate u (m, left to right) and height z; black frame, random rectangles.
Vector3d SyntheticScene::Impl::posterAlbedo(double u, double z) const {
  const double pu = u / kPosterW, pv = (kPosterTop - z) / kPosterH;
  if (pu < 0.02 || pu > 0.98 || pv < 0.025 || pv > 0.975) return Vector3d(0.08, 0.08, 0.08);
  Vector3d colour(0.92, 0.9, 0.85);
  for (const Rect& r : poster) {
    if (pu >= r.u0 && pu < r.u1 && pv >= r.v0 && pv < r.v1) colour = r.colour;
  }
  return colour;
}

// The east wall's unique poster: sharp-edged colour blobs.
Vector3d SyntheticScene::Impl::blobPosterAlbedo(double u, double z) const {
  const double n = fbm2(u * 3.0, z * 3.0, 3, salt + 6), m = fbm2(u * 6.0, z * 6.0, 2, salt + 7);
  if (n > 0.6) return Vector3d(0.9, 0.75, 0.1);
  if (n < 0.4) return m > 0.5 ? Vector3d(0.1, 0.3, 0.75) : Vector3d(0.15, 0.6, 0.3);
  return m > 0.55 ? Vector3d(0.8, 0.2, 0.3) : Vector3d(0.95, 0.95, 0.95);
}

// West (east = false, u = y) or east (u = -y) wall: skirting, the shared poster, paint.
Vector3d SyntheticScene::Impl::sideWallAlbedo(const Vector3d& p, bool east) const {
  const double u = east ? -p.y() : p.y(), z = p.z();
  if (z < kSkirting) return Vector3d(0.25, 0.18, 0.12) * (0.9 + 0.2 * fbm2(u * 20, z * 20, 2, salt + 8));
  const double poster_u = east ? poster_east_u : poster_west_u;
  if (u >= poster_u && u < poster_u + kPosterW && z <= kPosterTop && z > kPosterTop - kPosterH) {
    return posterAlbedo(u - poster_u, z);
  }
  if (east && u >= blob_poster_u && u < blob_poster_u + 0.9 && z > 1.1 && z < 1.9) {
    return blobPosterAlbedo(u, z);
  }
  const Vector3d& paint = east ? paint_east : paint_west;
  return paint * (0.92 + 0.16 * fbm2(u * 4.0, z * 4.0, 3, salt + (east ? 9 : 10)));
}

// South wall: strongly textured multi-octave colour wallpaper with blobs.
Vector3d SyntheticScene::Impl::southWallAlbedo(const Vector3d& p) const {
  const double u = p.x(), z = p.z();
  if (z < kSkirting) return Vector3d(0.25, 0.18, 0.12) * (0.9 + 0.2 * fbm2(u * 20, z * 20, 2, salt + 11));
  const double blob = fbm2(u * 1.5, z * 1.5, 2, salt + 12);
  if (blob > 0.66) return Vector3d(0.85, 0.35, 0.1) * (0.8 + 0.4 * fbm2(u * 8, z * 8, 2, salt + 13));
  const Vector3d n = colourFbm(Vector3d(u * 3.0, z * 3.0, 0.0), 4, false, salt + 14);
  return Vector3d(0.15 + 0.8 * contrast(n[0], 2.2), 0.15 + 0.8 * contrast(n[1], 2.2), 0.15 + 0.8 * contrast(n[2], 2.2));
}

// North wall: plain, almost uniform paint with a plain door (texture-poor).
Vector3d SyntheticScene::Impl::northWallAlbedo(const Vector3d& p) const {
  const double u = p.x(), z = p.z();
  const double du = u - door_x;
  if (du >= 0.0 && du < 0.9 && z < 2.05) {
    if (du < 0.04 || du > 0.86 || z > 2.01) return Vector3d(0.36, 0.27, 0.19);
    const double hu = du - 0.78, hz = z - 1.0;
    if (hu * hu + hz * hz < 0.03 * 0.03) return Vector3d(0.15, 0.15, 0.15);
    return Vector3d(0.56, 0.43, 0.31);
  }
  if (z < kSkirting) return Vector3d(0.25, 0.18, 0.12) * (0.9 + 0.2 * fbm2(u * 20, z * 20, 2, salt + 17));
  return paint_north * (0.985 + 0.03 * fbm2(u * 3.0, z * 3.0, 2, salt + 18));
}

// Ceiling: almost uniform white; light panels above the lights are emissive.
Vector3d SyntheticScene::Impl::ceilingAlbedo(const Vector3d& p, bool& emissive) const {
  for (const Vector3d& light : lights) {
    if (std::abs(p.x() - light.x()) < 0.3 && std::abs(p.y() - light.y()) < 0.3) {
      emissive = true;
      return Vector3d(1.0, 1.0, 0.97);
    }
  }
  return Vector3d(0.93, 0.93, 0.92) * (0.99 + 0.02 * fbm2(p.x() * 3.0, p.y() * 3.0, 2, salt + 19));
}

// Albedo of the furniture materials.
Vector3d SyntheticScene::Impl::objectAlbedo(int material, const Vector3d& p, const Vector3d& n) const {
  switch (material) {
    case kWood: {
      const double ring = std::hypot(p.x() + 2.6, p.z() + 0.4) * 9.0;
      const double w = frac(ring + 1.8 * fbm3(Vector3d(p.x() * 2.0, p.y() * 0.4, p.z() * 2.0), 3, salt + 20));
      return Vector3d(0.45, 0.28, 0.15) + smooth(w) * Vector3d(0.27, 0.24, 0.17);
    }
    case kCabinet: {
      const Box& b = boxes[2];
      const double cx = 0.5 * (b.lo.x() + b.hi.x());
      if (n.y() > 0.5 && std::abs(p.x() - cx) < 0.006) return Vector3d(0.12, 0.13, 0.15);
      const double hx = std::abs(p.x() - cx);
      if (n.y() > 0.5 && hx > 0.03 && hx < 0.05 && p.z() > 1.0 && p.z() < 1.2) return Vector3d(0.8, 0.8, 0.8);
      return Vector3d(0.36, 0.42, 0.52);
    }
    case kBlobs: {
      const double v = fbm3(p * 7.0, 3, salt + 21);
      return v > 0.56 ? Vector3d(0.95, 0.85, 0.1) : v < 0.44 ? Vector3d(0.1, 0.2, 0.8) : Vector3d(0.9, 0.9, 0.9);
    }
    case kChecker: {
      const int k = static_cast<int>(std::floor(p.x() * 8.0) + std::floor(p.y() * 8.0) + std::floor(p.z() * 8.0));
      return (k & 1) ? Vector3d(0.85, 0.2, 0.2) : Vector3d(0.95, 0.95, 0.9);
    }
    case kStripes: {
      if (p.z() > 0.4 && p.z() < 0.45) return Vector3d(0.1, 0.1, 0.1);
      const double angle = std::atan2(p.y() - pedestal.y(), p.x() - pedestal.x()) + kPi;
      return (static_cast<int>(angle / (2.0 * kPi) * 10.0) & 1) ? Vector3d(0.2, 0.6, 0.3) : Vector3d(0.9, 0.9, 0.85);
    }
    case kMarble: {
      const Vector3d v = colourFbm(p * 5.0, 3, true, salt + 22);
      return Vector3d(contrast(v[0], 2.5), contrast(v[1], 2.5), contrast(v[2], 2.5));
    }
    default: {  // kBall: six coloured segments around the vertical axis
      const double angle = std::atan2(p.y() - spheres[1].centre.y(), p.x() - spheres[1].centre.x()) + kPi;
      static const Vector3d kColours[3] = {{0.9, 0.15, 0.1}, {0.95, 0.85, 0.1}, {0.1, 0.3, 0.85}};
      return kColours[static_cast<int>(angle / (2.0 * kPi) * 6.0) % 3];
    }
  }
}

// world_from_camera of frame i: a perturbed loop around the room centre, looking roughly at the centre.
Eigen::Matrix4d SyntheticScene::Impl::pose(int i) const {
  const double s = static_cast<double>(i) / loop_frames;  // loops so far
  const double a = 2.0 * kPi * s + phase[0];
  const double dr = 0.08 * std::sin(2.0 * a + 0.6 * s + phase[1]) + 0.05 * std::sin(0.7 * s + phase[2]);
  // A squarish loop (third harmonic): closer to the room's rectangle than an ellipse.
  const double ex = std::cos(a) - 0.1 * std::cos(3.0 * a), ey = std::sin(a) + 0.1 * std::sin(3.0 * a);
  const Vector3d centre((2.0 + dr) * ex, (1.45 + dr) * ey, 1.5 + 0.22 * std::sin(3.0 * a + 0.45 * s + phase[3]));
  const double yaw = std::atan2(-centre.y(), -centre.x()) + 20.0 * kDeg * std::sin(a + 0.25 * s + phase[4]) +
                     8.0 * kDeg * std::sin(3.0 * a + 0.4 * s + phase[5]);
  const double pitch = -5.0 * kDeg + 8.0 * kDeg * std::sin(2.0 * a + 0.3 * s + phase[6]);
  const double roll = 3.0 * kDeg * std::sin(a + 0.7 * s + phase[7]);
  const Vector3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), std::sin(pitch));
  const Vector3d right = forward.cross(Vector3d::UnitZ()).normalized();
  const Vector3d down = forward.cross(right);
  Eigen::Matrix3d rotation;
  rotation << right, down, forward;  // columns: camera x (right), y (down), z (forward) in the world
  rotation = rotation * Eigen::AngleAxisd(roll, Vector3d::UnitZ()).toRotationMatrix();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation;
  m.topRightCorner<3, 1>() = centre;
  return m;
}

// Throws btrf::Error naming the first option out of range.
void SyntheticSceneOptions::validate() const {
  auto fail = [](const std::string& what) { throw Error("synthetic scene: " + what); };
  if (width <= 0 || width > 4096 || height <= 0 || height > 4096) {
    fail("image size must be within 1..4096, got " + std::to_string(width) + "x" + std::to_string(height));
  }
  if (frames < 1) fail("frames must be at least 1, got " + std::to_string(frames));
  if (block < 1) fail("block must be at least 1, got " + std::to_string(block));
  if (!(focal_px > 0.0) || !std::isfinite(focal_px)) fail("focal length must be positive and finite");
  if (!(depth_noise_m >= 0.0) || !std::isfinite(depth_noise_m)) fail("depth noise must be non-negative");
  if (!(image_noise >= 0.0) || !std::isfinite(image_noise)) fail("image noise must be non-negative");
  if (!(hole_fraction >= 0.0 && hole_fraction <= 0.9)) fail("hole fraction must be within [0, 0.9]");
}

// Validates the options (btrf::Error) and builds the seed-dependent scene.
SyntheticScene::SyntheticScene(const SyntheticSceneOptions& options)
    : options_(options), impl_((options.validate(), std::make_shared<const Impl>(options))) {}

// fx = fy = focal_px, principal point at (width / 2, height / 2).
CameraModel SyntheticScene::camera() const {
  CameraModel camera;
  camera.fx = camera.fy = options_.focal_px;
  camera.cx = options_.width / 2.0;
  camera.cy = options_.height / 2.0;
  camera.width = options_.width;
  camera.height = options_.height;
  return camera;
}

// world_from_camera of frame i; throws btrf::Error when i is out of range.
Eigen::Matrix4d SyntheticScene::pose(int i) const {
  if (i < 0 || i >= options_.frames) {
    throw Error("synthetic scene: frame " + std::to_string(i) + " out of range 0.." +
                std::to_string(options_.frames - 1));
  }
  return impl_->pose(i);
}

namespace {

// Hole mask (255 = hole) of random discs covering about fraction of the image.
cv::Mat holeMask(int width, int height, double fraction, std::mt19937_64& rng) {
  cv::Mat mask = cv::Mat::zeros(height, width, CV_8UC1);
  const double target = fraction * width * height;
  std::uniform_real_distribution<double> ux(0.0, width), uy(0.0, height);
  std::uniform_real_distribution<double> ur(std::max(0.7, 0.008 * width), std::max(1.5, 0.035 * width));
  double covered = 0.0;
  for (int k = 0; covered < target && k < 1000000; ++k) {
    const double x = ux(rng), y = uy(rng), r = ur(rng);
    const int r0 = std::max(0, static_cast<int>(y - r)), r1 = std::min(height - 1, static_cast<int>(y + r));
    const int c0 = std::max(0, static_cast<int>(x - r)), c1 = std::min(width - 1, static_cast<int>(x + r));
    for (int row = r0; row <= r1; ++row) {
      uint8_t* m = mask.ptr<uint8_t>(row);
      for (int col = c0; col <= c1; ++col) {
        const double dx = col + 0.5 - x, dy = row + 0.5 - y;
        if (dx * dx + dy * dy <= r * r && m[col] == 0) {
          m[col] = 255;
          covered += 1.0;
        }
      }
    }
  }
  return mask;
}

}  // namespace

// Ray-casts frame i: exact geometry, then colour noise, depth noise and holes (per-row RNG streams).
RgbdFrame SyntheticScene::render(int i) const {
  RgbdFrame frame;
  frame.world_from_camera = pose(i);  // checks i
  frame.has_pose = true;
  frame.camera = camera();
  char name[48];
  std::snprintf(name, sizeof(name), "synthetic/frame-%06d", i);
  frame.name = name;
  const int w = options_.width, h = options_.height;
  const uint64_t fseed = frameSeed(options_.seed, i);
  std::mt19937_64 rng(fseed);
  const cv::Mat holes = holeMask(w, h, options_.hole_fraction, rng);
  frame.color.create(h, w, CV_8UC3);
  frame.depth.create(h, w, CV_32FC1);
  const Eigen::Matrix3d rotation = frame.world_from_camera.topLeftCorner<3, 3>();
  const Vector3d origin = frame.world_from_camera.topRightCorner<3, 1>();
  const CameraModel cam = frame.camera;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Impl& scene = *impl_;
#pragma omp parallel for schedule(static)
  for (int r = 0; r < h; ++r) {
    GaussianSource gauss(mixSeed(fseed ^ mixSeed(0xC0FFEEull + r)));  // noise per row: thread-count free
    cv::Vec3b* out_color = frame.color.ptr<cv::Vec3b>(r);
    float* out_depth = frame.depth.ptr<float>(r);
    const uint8_t* hole = holes.ptr<uint8_t>(r);
    const Vector3d row_dir = rotation.col(1) * ((r - cam.cy) / cam.fy) + rotation.col(2);
    for (int c = 0; c < w; ++c) {
      const Vector3d d = row_dir + rotation.col(0) * ((c - cam.cx) / cam.fx);  // camera z component 1
      const Hit hit = scene.cast(origin, d);
      const Vector3d rgb = scene.radiance(hit, origin + hit.t * d);
      for (int k = 0; k < 3; ++k) {
        const double v = 255.0 * rgb[2 - k] + options_.image_noise * gauss.next();
        out_color[c][k] = static_cast<uint8_t>(std::min(255.0, std::max(0.0, std::round(v))));
      }
      const double z = hit.t;  // depth along the optical axis: d has camera z = 1
      const double noisy = z + options_.depth_noise_m * z * z * gauss.next();
      const bool grazing = std::abs(hit.normal.dot(d)) < kGrazingCos * d.norm();
      out_depth[c] = (hole[c] || grazing || z > kMaxDepth || !(noisy > 0.0)) ? nan : static_cast<float>(noisy);
    }
  }
  return frame;
}

// Writes the flat folder, frames in parallel; throws btrf::Error naming the first file that failed.
void SyntheticScene::writeFlatFolder(const std::string& dir, const std::function<void(int done)>& progress) const {
  createFolder(dir);
  writeFlatIntrinsics(dir, camera());
  std::string train, test;
  for (int i = 0; i < options_.frames; ++i) (isTraining(i) ? train : test) += flatFrameStem(i) + "\n";
  writeTextFile(dir + "/train.txt", train);
  writeTextFile(dir + "/test.txt", test);
  std::string first_error;
  std::atomic<bool> failed(false);
  int done = 0;
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < options_.frames; ++i) {
    if (failed) continue;
    try {
      writeFlatFrame(dir, i, render(i));
    } catch (const std::exception& e) {
#pragma omp critical(btrf_synthetic_state)
      if (first_error.empty()) first_error = e.what();
      failed = true;
    }
#pragma omp critical(btrf_synthetic_state)
    {
      ++done;
      try {
        if (progress && !failed) progress(done);
      } catch (...) {
        failed = true;  // the caller's own exception type is lost; the message says so
        first_error = first_error.empty() ? "progress callback failed" : first_error;
      }
    }
  }
  if (failed) throw Error(first_error);
}

}  // namespace btrf
