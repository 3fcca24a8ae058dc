#pragma once
// Training-time view augmentation: virtual views of each training frame from cameras rotated about its centre.
// A rotation about the optical centre has no parallax: the new view is an exact warp of colour and depth (the
// homography K R^T K^-1 back into the frame), so nothing has to be invented except where the rotated camera sees
// past the frame's border (no depth there: those pixels are never sampled). The pixel-comparison features are not
// invariant to the camera's roll and tilt; the virtual views show the forest the same surfaces as a camera turned
// away from the recorded one would (learned relocalizers such as DSAC* and ACE augment their training images in
// the same spirit).
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "btrf/forest/training_options.h"
#include "btrf/geometry/frame.h"

namespace btrf {

// The frame seen from a camera at the same centre rotated by camera_from_rotated (X = R X' for the new camera's
// point X'): colour bilinearly, depth by the nearest source pixel, as z in the new camera; pixels whose ray leaves
// the frame get black colour and invalid (NaN) depth. world_from_camera becomes world_from_camera * [R | 0].
RgbdFrame rotatedView(const RgbdFrame& frame, const Eigen::Matrix3d& camera_from_rotated);

// The frames followed by options.views rotated views of each (angles drawn from seed: the same seed gives the same
// views); the frames themselves when options.views is 0. Frames need depth and a pose.
std::vector<RgbdFrame> withRotatedViews(const std::vector<RgbdFrame>& frames, const ViewAugmentationOptions& options,
                                        uint64_t seed);

}  // namespace btrf
