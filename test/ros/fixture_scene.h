#pragma once
// The synthetic scene of the rostest fixture model. Must match the fixture command in CMakeLists.txt:
// btrf_make_synthetic --frames 60 --width 320 --height 240 --block 10 (focal length 585 * width / 640), and
// btrf_train --trees 3.
#include "btrf/synthetic/synthetic.h"

namespace btrf_test {

constexpr int kFixtureTrees = 3;

inline const btrf::SyntheticScene& fixtureScene() {
  static const btrf::SyntheticScene s([] {
    btrf::SyntheticSceneOptions o;
    o.width = 320;
    o.height = 240;
    o.focal_px = 292.5;
    o.frames = 60;
    o.block = 10;
    return o;
  }());
  return s;
}

}  // namespace btrf_test
