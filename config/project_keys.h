// The top-level keys of a project file, declared once so that the loader ("did you mean"), the
// `init` template and docs/config.md cannot disagree about them. Internal to config/.
#pragma once

#include <string>
#include <vector>

namespace s2m::detail {

struct ProjectKey {
  std::string name;
  std::string type;          // as shown in docs/config.md
  std::string default_text;  // "" for required keys or "none"
  bool required = false;
  std::string doc;  // one line
};

// In the order the template writes them.
const std::vector<ProjectKey>& project_keys();

}  // namespace s2m::detail
