// The preprocess stage adapter: reads every scan of the project, runs preprocess_scan on each with
// one project-wide resolution, writes workspace/preprocess/<scan>.ply and summary.yaml.
#pragma once

#include <memory>

#include "pipeline/stage/stage.h"

namespace s2m {

std::unique_ptr<Stage> make_preprocess_stage();

}  // namespace s2m
