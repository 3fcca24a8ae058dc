#pragma once
// The synthetic scenes of the unit tests, 320 x 240 frames at the 585 px camera's field of view: the RGB-only tests'
// (80 frames in training and test blocks of 10), and the end-to-end test's (120 frames in blocks of 20) with its
// forest options.
#include "btrf/forest/training_options.h"
#include "btrf/synthetic/synthetic.h"

namespace btrf {
namespace test {

inline SyntheticSceneOptions rgbSceneOptions() {
  SyntheticSceneOptions so;
  so.width = 320;
  so.height = 240;
  so.focal_px = 292.5;
  so.frames = 80;
  so.block = 10;
  return so;
}

inline SyntheticSceneOptions endToEndSceneOptions() {
  SyntheticSceneOptions so = rgbSceneOptions();
  so.frames = 120;
  so.block = 20;
  return so;
}

inline TrainingOptions endToEndTrainingOptions() {
  TrainingOptions t;
  t.num_trees = 3;
  t.pixels_per_frame = 2000;
  t.max_offset_pm = 65.f;  // half the image size: offsets scale with the focal length
  t.wht.patch_size_pm = 32.f;
  return t;
}

}  // namespace test
}  // namespace btrf
