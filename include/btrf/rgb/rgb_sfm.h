#pragma once
// Training samples of the RGB-only forest from an SfM model (COLMAP text or VisualSfM .nvm), as the paper
// does for Cambridge Landmarks: the model's 3D points observed in an image are projected with its pose;
// each detected SIFT keypoint (undistorted) takes the scene coordinate of the nearest projection within
// max_distance_px (1 pixel in the paper).
#include <string>

#include "btrf/dataset/colmap.h"
#include "btrf/dataset/dataset.h"
#include "btrf/rgb/rgb_forest.h"

namespace btrf {

RgbSampleSet rgbSamplesFromSfm(const cv::Mat& color, const SfmModel& model, const SfmImage& image,
                               const RgbTrainingOptions& options, double max_distance_px = 1.0);

// Every image of the model, read from image_dir/NAME (in parallel). Throws btrf::Error naming an image that
// cannot be read or whose size disagrees with its camera. *camera gets the first image's pinhole camera.
RgbSampleSet rgbSamplesFromSfmModel(const SfmModel& model, const std::string& image_dir,
                                    const RgbTrainingOptions& options, CameraModel* camera,
                                    double max_distance_px = 1.0);

// Training samples from every frame of an RGB-D dataset that has a pose (rgbSamplesFromRgbd per frame, in
// parallel, in dataset order); depth_camera maps the depth image (see rgbSamplesFromRgbd). The labels are then
// refined by triangulateLabels (btrf/rgb/label_triangulation.h) unless options.triangulation.neighbours is 0;
// *triangulation (optional) gets its figures. Throws the first frame's error in dataset order (an unreadable
// image, a frame without depth, no frame with a pose).
struct LabelTriangulationStats;
RgbSampleSet rgbSamplesFromDataset(const Dataset& dataset, const CameraModel& depth_camera,
                                   const RgbTrainingOptions& options, LabelTriangulationStats* triangulation = nullptr);

// The same from frames already loaded (each with its pose, depth and camera, the depth read at the keypoint's own
// pixel: registered to colour), as btrf_train --sift-forest trains the SIFT forest beside an RGB-D model. Throws on
// a frame without depth or no frame.
RgbSampleSet rgbSamplesFromFrames(const std::vector<RgbdFrame>& frames, const RgbTrainingOptions& options,
                                  LabelTriangulationStats* triangulation = nullptr);

}  // namespace btrf
