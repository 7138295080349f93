# Tests of the virtual range scanners and their scenes (tools/simulator).
s2m_add_test(tools_shapes_test SOURCES shapes_test.cpp LIBS s2m_sim)
s2m_add_test(tools_simulator_test SOURCES simulator_test.cpp LIBS s2m_sim)
s2m_add_test(tools_lidar_test SOURCES lidar_test.cpp LIBS s2m_sim)
s2m_add_test(tools_depth_camera_test SOURCES depth_camera_test.cpp LIBS s2m_sim)
s2m_add_test(tools_scenes_test SOURCES scenes_test.cpp LIBS s2m_sim)
s2m_add_test(tools_trajectory_test SOURCES trajectory_test.cpp LIBS s2m_sim)
# Need the core writers (scan_io, conf, ply), yaml-cpp and the project loader to read the project back.
s2m_add_test(tools_sim_project_test SOURCES sim_project_test.cpp LIBS s2m_sim s2m_config yaml-cpp)
# Runs the scan2mesh-sim executable.
s2m_add_test(tools_sim_cli_test SOURCES sim_cli_test.cpp LIBS s2m_core)
add_dependencies(tools_sim_cli_test scan2mesh-sim)
