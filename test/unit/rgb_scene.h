#pragma once
// The synthetic scene of the RGB-only tests: 320 x 240 frames at the 585 px camera's field of view, 80 frames in
// training and test blocks of 10.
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

}  // namespace test
}  // namespace btrf
