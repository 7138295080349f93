// The pipeline's stages in order. Adding a stage is one line here.
#pragma once

#include <memory>
#include <vector>

#include "pipeline/stage/stage.h"

namespace s2m {

// Every stage, in pipeline order.
const std::vector<std::unique_ptr<Stage>>& stage_registry();

// Their config schemas, in the same order (for load_project, init and docs).
std::vector<const SectionSchema*> stage_schemas();

// The stage of that name, or nullptr.
const Stage* find_stage(const std::string& name);

}  // namespace s2m
