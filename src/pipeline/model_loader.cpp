#include "btrf/pipeline/model_loader.h"

#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/rgb/rgb_model_file.h"

namespace btrf {

const char* toString(ModelKind kind) {
  return kind == ModelKind::kRgbd ? "RGB-D" : "RGB";
}

std::shared_ptr<const Relocalizer> openRelocalizer(const std::string& path, const PipelineOptions& options) {
  options.validate();
  if (isRgbModelFile(path))
    return std::make_shared<const RgbRelocalizer>(std::make_shared<const RgbForest>(loadRgbForest(path)), options.rgb);
  return std::make_shared<const RgbdRelocalizer>(std::make_shared<const Forest>(loadForest(path)), options.rgbd);
}

}  // namespace btrf
