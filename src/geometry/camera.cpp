#include "btrf/geometry/camera.h"

#include <cmath>
#include <sstream>

#include "btrf/error.h"

namespace btrf {

void CameraModel::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(fx) || !positive(fy) || !std::isfinite(cx) || !std::isfinite(cy) || width <= 0 || height <= 0 ||
      width > kMaxImageSide || height > kMaxImageSide) {
    std::ostringstream s;
    s << "invalid camera model: fx=" << fx << " fy=" << fy << " cx=" << cx << " cy=" << cy << " size=" << width << "x"
      << height;
    throw Error(s.str());
  }
}

}  // namespace btrf
