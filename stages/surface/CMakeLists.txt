# Surface: merge of the aligned scans, implicit surface (CGAL Poisson) or advancing front,
# trimming of unsupported surface, as library s2m_surface_algo; the stage adapter as s2m_surface.
add_library(s2m_surface_algo
  advancing_front.cpp
  merge.cpp
  mesh_finish.cpp
  poisson.cpp
  trim.cpp
)
# CGAL's Poisson solver needs its Eigen support (sparse conjugate gradient).
include(CGAL_Eigen3_support)
target_link_libraries(s2m_surface_algo PUBLIC s2m_core s2m_config s2m_mesh PRIVATE CGAL::CGAL CGAL::Eigen3_support)

add_library(s2m_surface surface_stage.cpp)
target_link_libraries(s2m_surface PUBLIC s2m_surface_algo s2m_preprocess s2m_global_relaxation)
