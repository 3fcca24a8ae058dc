#pragma once
// The synthetic scene as an SfM model (what COLMAP would reconstruct from its training frames): a 3D point
// for every SIFT keypoint of a training frame with valid depth (its scene coordinate from the depth and the
// pose), observed at that keypoint and projected into every other training frame that sees it (inside the
// image, depth within 2 % of the rendered depth there). One PINHOLE camera; images named
// frame-%06d.color.png as in SyntheticScene::writeFlatFolder.
#include "btrf/dataset/colmap.h"
#include "btrf/synthetic/synthetic.h"
#include "btrf/rgb/sift_features.h"

namespace btrf {

SfmModel syntheticSfmModel(const SyntheticScene& scene, const SiftOptions& sift = {});

}  // namespace btrf
