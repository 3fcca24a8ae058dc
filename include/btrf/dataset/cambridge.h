#pragma once
// Cambridge Landmarks (Kendall et al. 2015), the layout of the paper's outdoor experiment:
//   DIR/dataset_train.txt, DIR/dataset_test.txt: three header lines ("Visual Landmark Dataset V1",
//   "ImageFile, Camera Position [X Y Z W P Q R]", blank), then "seqN/frameNNNNN.png X Y Z W P Q R": the camera
//   centre in the world and the quaternion W P Q R (= w x y z) of the world-to-camera rotation, as in the
//   VisualSfM model the poses come from;
//   DIR/reconstruction.nvm: that VisualSfM model (NVM_V3).
// Malformed lines throw btrf::Error naming the file and the line.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "btrf/dataset/colmap.h"
#include "btrf/dataset/dataset.h"

namespace btrf {

struct CambridgeFrame {
  std::string name;  // image path relative to DIR
  Eigen::Matrix4d world_from_camera = Eigen::Matrix4d::Identity();
};

std::vector<CambridgeFrame> readCambridgeSplit(const std::string& path);

// NVM_V3: "<n cameras>", then per camera "<file> <focal> <qw qx qy qz> <centre x y z> <radial distortion> 0",
// then "<n points>", then per point "<x y z> <r g b> <n> (<image index> <feature index> <x> <y>)*" with the
// measurements relative to the image centre. Each image gets its own camera (focal f, principal point at
// the centre of the width x height image). The radial distortion is not applied (Cambridge's is small);
// keypoints are the measurements shifted by the image centre.
SfmModel readNvm(const std::string& path, int width, int height);

// The frames of DIR/dataset_<split>.txt (split "train" or "test") as a Dataset of colour images with poses
// and without depth, seen by `camera` (the split files carry no intrinsics).
Dataset openCambridge(const std::string& dir, const std::string& split, const CameraModel& camera);

// openDataset's Cambridge format: the frames of options.split_file (a dataset_*.txt; relative paths are taken
// from DIR; empty: dataset_train.txt then dataset_test.txt), seen by the camera of options.intrinsics (fx
// required; fy = fx, cx and cy the centre of the first image unless given).
Dataset openCambridgeFolder(const std::string& dir, const DatasetOptions& options);

// An NVM model (btrf_train --nvm) with its images in images_dir: the image size is the first image's (NVM
// files do not carry it); an image listed as .jpg that exists only as .png is taken as the .png. Image names
// are relative to images_dir.
SfmModel openNvm(const std::string& nvm_path, const std::string& images_dir);

}  // namespace btrf
