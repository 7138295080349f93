# The virtual range scanners (turntable scanner, LiDAR, depth camera) and their test scenes: a
# library the tests use, and the scan2mesh-sim command.
add_library(s2m_sim
  depth_camera.cpp
  lidar.cpp
  ray_caster.cpp
  scenes.cpp
  shapes.cpp
  sim_project.cpp
  simulator.cpp
  trajectory.cpp
)
target_link_libraries(s2m_sim PUBLIC s2m_core s2m_mesh PRIVATE CGAL::CGAL)

add_executable(scan2mesh-sim scan2mesh_sim.cpp)
target_link_libraries(scan2mesh-sim PRIVATE s2m_sim CLI11::CLI11)
