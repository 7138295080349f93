# Surface: merge of the aligned scans, implicit surface (CGAL Poisson) or advancing front,
# trimming of unsupported surface, and the stage adapter.
add_library(s2m_surface
  advancing_front.cpp
  level_set.cpp
  merge.cpp
  mls.cpp
  decimate.cpp
  colorize.cpp
  holes.cpp
  mesh_finish.cpp
  poisson.cpp
  quality.cpp
  surface_options.cpp
  surface_stage.cpp
  trim.cpp
)
# CGAL's Poisson solver needs its Eigen support (sparse conjugate gradient).
include(CGAL_Eigen3_support)
target_link_libraries(s2m_surface PUBLIC s2m_core s2m_config s2m_mesh s2m_preprocess s2m_global_relaxation
  PRIVATE CGAL::CGAL CGAL::Eigen3_support)
# CGAL 5.5's Poisson_reconstruction_function::Cell_hint::get() binds a reference to *m_cell while
# the hint is the null pointer it starts as (CGAL's code, whatever the input): in a sanitized
# build the file instantiating it goes without UBSan's null check, everything else keeps it.
if(SCAN2MESH_SANITIZE)
  set_source_files_properties(poisson.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=null)
endif()
