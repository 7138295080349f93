add_library(s2m_core
  conf.cpp
  coordinate_offset.cpp
  errors.cpp
  files.cpp
  intrinsic_frame.cpp
  kdtree.cpp
  las.cpp
  math.cpp
  mesh_scan.cpp
  overlap.cpp
  pairs.cpp
  parallel.cpp
  spanning_tree.cpp
  ply.cpp
  progress.cpp
  projection.cpp
  ptx.cpp
  readable.cpp
  rigid_fit.cpp
  robust_stats.cpp
  scan_io.cpp
  text.cpp
  units.cpp
  voxel_grid.cpp
)
target_include_directories(s2m_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/scan2mesh>)
target_link_libraries(s2m_core PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX yaml-cpp PRIVATE FLANN::FLANN OpenSSL::Crypto)
# A sanitized build's libraries need the sanitizer runtime wherever they are linked, also in a
# project that uses the installed package: every stage library links s2m_core.
if(SCAN2MESH_SANITIZE)
  target_link_options(s2m_core INTERFACE -fsanitize=address,undefined)
endif()

# Triangle meshes: files through OpenMesh, hygiene checks, distances to points (CGAL AABB tree).
add_library(s2m_mesh
  mesh_check.cpp
  mesh_io.cpp
  mesh_closest.cpp
  mesh_metrics.cpp
)
target_link_libraries(s2m_mesh PUBLIC s2m_core PRIVATE OpenMeshCore CGAL::CGAL)
