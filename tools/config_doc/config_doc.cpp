// Prints docs/config.md from the option declarations of every stage:
//   build/tools/config_doc/scan2mesh-config-doc > docs/config.md
// The test tests/app/config_doc_test.cpp fails when the committed file is out of step.
#include <cstdio>

#include "config/project.h"
#include "pipeline/app/registry.h"

int main() {
  std::fputs(s2m::config_reference_markdown(s2m::stage_schemas()).c_str(), stdout);
  return 0;
}
