# The engine (manifest, runner) knows no stage; the app (registry, CLI) knows them all.
add_library(s2m_engine
  manifest.cpp
  workspace_lock.cpp
  runner.cpp
)
target_link_libraries(s2m_engine PUBLIC s2m_config s2m_core yaml-cpp)

# Measurement against a ground truth (`evaluate`, and the report's evaluation section).
add_library(s2m_evaluate evaluate.cpp)
target_link_libraries(s2m_evaluate PUBLIC s2m_engine s2m_preprocess s2m_global_relaxation s2m_pairwise_icp
  s2m_initial_alignment s2m_surface s2m_mesh)

add_library(s2m_app
  cli.cpp
  registry.cpp
  workflow.cpp
)
target_link_libraries(s2m_app PUBLIC s2m_engine s2m_evaluate s2m_report s2m_preprocess s2m_initial_alignment
  s2m_pairwise_icp s2m_global_relaxation s2m_surface s2m_mesh s2m_export CLI11::CLI11)

add_executable(scan2mesh main.cpp)
target_link_libraries(scan2mesh PRIVATE s2m_app)
