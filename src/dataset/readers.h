#pragma once
// Internals of the dataset readers (src/dataset/ only, not installed).
#include <filesystem>
#include <string>
#include <vector>

#include "btrf/dataset/dataset.h"
#include "btrf/error.h"

namespace btrf {
namespace dataset_detail {

namespace fs = std::filesystem;

// "PATH line N: what": the form of every error about the content of a text file.
Error lineError(const std::string& path, int line, const std::string& what);

// Every line of a text file, without line terminators (LF or CRLF). Throws naming the path when the file
// is missing or unreadable.
std::vector<std::string> readLines(const std::string& path);

// Whitespace-separated tokens (space, tab, CR, LF).
std::vector<std::string> splitTokens(const std::string& line);

// The line without a '#' comment and without surrounding whitespace.
std::string stripComment(const std::string& line);

// A decimal number (locale-independent; "inf", "-inf" and "nan" accepted). Throws lineError otherwise.
double parseNumber(const std::string& token, const std::string& path, int line);

bool isRegularFile(const fs::path& path);
bool isDirectory(const fs::path& path);

// Entries of a folder (not recursive), sorted by name. Throws naming the folder when it cannot be listed.
std::vector<fs::directory_entry> listFolder(const fs::path& folder);

// True when the file name is "frame-N.color.png", "frame-N.color.jpg" or "frame-N.color.jpeg".
bool isFrameColorFile(const std::string& file_name);

// Frames frame-N.color.{png,jpg,jpeg} of a folder in numeric order of N, with frame-N.depth.png and
// frame-N.pose.txt where they exist (a pose with non-finite values gives has_pose = false). Names are
// name_prefix + "frame-N" (N as written in the file name).
std::vector<FrameRecord> scanFrameFolder(const fs::path& folder, const std::string& name_prefix, double depth_scale_m);

// Width and height of the camera from the first frame: its depth image when it has one (the reference that
// load() resizes colour to), else its colour image.
void setCameraSizeFromFirstFrame(Dataset& dataset);

// A 3x3 pinhole matrix (last row 0 0 1, positive finite focal lengths); throws btrf::Error naming the file.
Eigen::Matrix3d readIntrinsicsFile(const std::string& path);

Dataset readSevenScenes(const std::string& root);
Dataset readFlat(const std::string& root);
Dataset readTwelveScenes(const std::string& root);
Dataset readTum(const std::string& root);

// Keeps the frames that the split file selects (see dataset.h), in dataset order.
void applySplit(Dataset& dataset, const std::string& split_file);

}  // namespace dataset_detail
}  // namespace btrf
