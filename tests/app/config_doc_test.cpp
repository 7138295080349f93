// docs/config.md must be what the option declarations generate, so the docs never drift.
#include <gtest/gtest.h>

#include "config/project.h"
#include "pipeline/app/registry.h"
#include "pipeline/core/files.h"

namespace s2m {
namespace {

TEST(ConfigDoc, CommittedFileMatchesDeclarations) {
  const std::string expected = config_reference_markdown(stage_schemas());
  const std::string committed = read_text_file(std::string(S2M_SOURCE_DIR) + "/docs/config.md");
  EXPECT_EQ(committed, expected) << "docs/config.md is out of date: regenerate it with "
                                    "build/tools/config_doc/scan2mesh-config-doc > docs/config.md";
}

TEST(ConfigDoc, EveryStageOptionIsDocumented) {
  const std::string doc = config_reference_markdown(stage_schemas());
  for (const SectionSchema* schema : stage_schemas()) {
    ASSERT_FALSE(schema->declarations().empty()) << schema->section();
    for (const OptionDecl& d : schema->declarations()) {
      EXPECT_FALSE(d.doc.empty()) << schema->section() << "." << d.name << " has no doc line";
      EXPECT_NE(doc.find("`" + d.name + "`"), std::string::npos) << d.name;
    }
  }
}

}  // namespace
}  // namespace s2m
