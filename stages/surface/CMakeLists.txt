# Surface: merge of the aligned scans, implicit surface (CGAL Poisson) or advancing front,
# trimming of unsupported surface, and the stage adapter.
add_library(s2m_surface
  advancing_front.cpp
  level_set.cpp
  merge.cpp
  mls.cpp
  mesh_finish.cpp
  poisson.cpp
  surface_stage.cpp
  trim.cpp
)
# CGAL's Poisson solver needs its Eigen support (sparse conjugate gradient).
include(CGAL_Eigen3_support)
target_link_libraries(s2m_surface PUBLIC s2m_core s2m_config s2m_mesh s2m_preprocess s2m_global_relaxation
  PRIVATE CGAL::CGAL CGAL::Eigen3_support)
