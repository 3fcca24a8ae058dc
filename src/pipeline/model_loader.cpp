#include "btrf/pipeline/model_loader.h"

#include <filesystem>
#include <fstream>

#include "btrf/error.h"
#include "btrf/forest/model_file.h"
#include "btrf/map/map_refinement.h"
#include "btrf/pipeline/rgb_relocalizer.h"
#include "btrf/pipeline/rgbd_relocalizer.h"
#include "btrf/rgb/rgb_model_file.h"

namespace btrf {

const char* toString(ModelKind kind) {
  return kind == ModelKind::kRgbd ? "RGB-D" : "RGB";
}

std::string siftForestPathFor(const std::string& model_path) {
  const std::filesystem::path p(model_path);
  if (p.extension() == ".btrf") return (p.parent_path() / (p.stem().string() + ".sift.btrf")).string();
  return model_path + ".sift.btrf";
}

std::shared_ptr<const Relocalizer> openRelocalizer(const std::string& path, const PipelineOptions& options,
                                                   const std::string& given_sift_path) {
  std::string sift_path = given_sift_path;
  bool beside = false;
  if (sift_path.empty() && !isRgbModelFile(path)) {
    std::error_code ec;
    const std::string companion = siftForestPathFor(path);
    if (std::filesystem::exists(companion, ec)) sift_path = companion, beside = true;
  }
  options.validate();
  if (isRgbModelFile(path)) {
    if (!sift_path.empty())
      throw Error(path + " is an RGB model: a SIFT forest (" + sift_path + ") joins an RGB-D model only");
    return std::make_shared<const RgbRelocalizer>(std::make_shared<const RgbForest>(loadRgbForest(path)), options.rgb);
  }
  std::shared_ptr<const RgbForest> sift;
  if (!sift_path.empty()) {
    if (!std::ifstream(sift_path, std::ios::binary))
      throw Error("cannot open " + sift_path + " (the SIFT forest's model)");
    if (!isRgbModelFile(sift_path))
      throw Error(sift_path + " is not an RGB model (btrf_train --mode rgb): it has no SIFT forest to join " + path);
    try {
      sift = std::make_shared<const RgbForest>(loadRgbForest(sift_path));
    } catch (const Error& e) {
      if (!beside) throw;
      throw Error(std::string(e.what()) + " (the SIFT forest beside the model " + path +
                  ": remove it to run without it, or train again)");
    }
  }
  auto forest = std::make_shared<const Forest>(loadForest(path));
  return std::make_shared<const RgbdRelocalizer>(std::move(forest), options.rgbd, std::move(sift), nullptr,
                                                 openMapRefiner(path));
}

}  // namespace btrf
