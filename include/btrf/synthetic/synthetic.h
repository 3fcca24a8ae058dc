#pragma once
// A synthetic RGB-D scene: a ray-cast room (textured walls, floor, ceiling) with a few textured objects,
// seen by a camera along a smooth trajectory. Deterministic for a seed. It is the package's embedded
// default scene (demo) and the fixture of the tests. Made to be not trivial: texture-poor regions,
// repeated texture, depth noise and holes.
// World frame: z up, the room spans x in [-3, 3], y in [-2.5, 2.5], z in [0, 3] metres (floor at z = 0).
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "btrf/geometry/frame.h"

namespace btrf {

struct SyntheticSceneOptions {
  uint64_t seed = 1;
  int width = 640;
  int height = 480;
  double focal_px = 585.0;       // fx = fy; cx, cy at the image centre
  int frames = 200;              // trajectory length
  int block = 20;                // train/test split in alternating blocks of this many frames
  double depth_noise_m = 0.004;  // std. dev. of the depth noise at 1 m (grows with depth squared)
  double hole_fraction = 0.03;   // fraction of pixels with invalid depth (holes, in blobs)
  double image_noise = 3.0;      // std. dev. of colour noise, grey levels
  void validate() const;         // throws btrf::Error
};

class SyntheticScene {
 public:
  explicit SyntheticScene(const SyntheticSceneOptions& options);
  const SyntheticSceneOptions& options() const { return options_; }
  CameraModel camera() const;
  int frameCount() const { return options_.frames; }
  // Frame i of the trajectory (0 <= i < frames), with ground-truth pose, depth already in metres.
  RgbdFrame render(int i) const;
  // world_from_camera of frame i.
  Eigen::Matrix4d pose(int i) const;
  // True when frame i belongs to the training split (blocks alternate train, test, train, ...).
  bool isTraining(int i) const { return (i / options_.block) % 2 == 0; }

  // Writes the scene as a flat folder that btrf::openDataset reads: frame-%06d.color.png (BGR),
  // frame-%06d.depth.png (uint16 mm, 0 invalid), frame-%06d.pose.txt, camera-intrinsics.txt, train.txt,
  // test.txt. Creates DIR if needed; throws btrf::Error when a file cannot be written. progress, when
  // set, is called (serialised, from any thread) with the number of frames written so far.
  void writeFlatFolder(const std::string& dir, const std::function<void(int done)>& progress = {}) const;

 private:
  SyntheticSceneOptions options_;
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

}  // namespace btrf
