#include "pipeline/app/registry.h"

#include "stages/export/export_stage.h"
#include "stages/global_relaxation/global_relaxation_stage.h"
#include "stages/initial_alignment/initial_alignment_stage.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess_stage.h"
#include "stages/surface/surface_stage.h"

namespace s2m {

const std::vector<std::unique_ptr<Stage>>& stage_registry() {
  static const std::vector<std::unique_ptr<Stage>> stages = [] {
    std::vector<std::unique_ptr<Stage>> s;
    s.push_back(preprocess::make_preprocess_stage());
    s.push_back(align::make_initial_alignment_stage());
    s.push_back(icp::make_pairwise_icp_stage());
    s.push_back(relax::make_global_relaxation_stage());
    s.push_back(surface::make_surface_stage());
    s.push_back(exporter::make_export_stage());
    return s;
  }();
  return stages;
}

std::vector<const SectionSchema*> stage_schemas() {
  std::vector<const SectionSchema*> out;
  for (const auto& s : stage_registry()) out.push_back(&s->schema());
  return out;
}

const Stage* find_stage(const std::string& name) {
  for (const auto& s : stage_registry())
    if (s->name() == name) return s.get();
  return nullptr;
}

}  // namespace s2m
