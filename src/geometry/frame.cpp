#include "btrf/geometry/frame.h"

#include <sstream>

#include "btrf/error.h"

namespace btrf {

void RgbdFrame::validate() const {
  camera.validate();
  if (color.empty()) throw Error("frame " + name + ": colour image is empty");
  if (color.type() != CV_8UC3) throw Error("frame " + name + ": colour image must be 8-bit, 3 channels (BGR)");
  if (color.cols != camera.width || color.rows != camera.height) {
    std::ostringstream s;
    s << "frame " << name << ": colour image is " << color.cols << "x" << color.rows << " but the camera is "
      << camera.width << "x" << camera.height;
    throw Error(s.str());
  }
  if (!depth.empty()) {
    if (depth.type() != CV_32FC1) throw Error("frame " + name + ": depth must be CV_32FC1 metres");
    if (depth.size() != color.size()) {
      std::ostringstream s;
      s << "frame " << name << ": depth is " << depth.cols << "x" << depth.rows << " but colour is " << color.cols
        << "x" << color.rows;
      throw Error(s.str());
    }
  }
}

}  // namespace btrf
