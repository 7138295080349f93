add_library(s2m_config
  project.cpp
  schema.cpp
  templates.cpp
  vocabulary.cpp
  yaml_util.cpp
)
target_link_libraries(s2m_config PUBLIC s2m_core yaml-cpp)
