#pragma once
// The options of every pipeline in one value: what the node, dynamic_reconfigure and the tools hold, and what
// a Relocalizer is made with. Each pipeline reads its own part; `threads` of the table sets both.
#include "btrf/pipeline/rgb_options.h"
#include "btrf/pipeline/rgbd_options.h"

namespace btrf {

struct PipelineOptions {
  RgbdRelocalizerOptions rgbd;
  RgbRelocalizerOptions rgb;
  void validate() const {  // throws btrf::Error naming the field
    rgbd.validate();
    rgb.validate();
  }
};

}  // namespace btrf
