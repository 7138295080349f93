# Surface stage tests (simulated scans of known shapes, hand-built meshes).
s2m_add_test(surface_trim_test SOURCES trim_test.cpp LIBS s2m_surface)
s2m_add_test(surface_merge_test SOURCES merge_test.cpp LIBS s2m_surface)
s2m_add_test(surface_poisson_test SOURCES poisson_test.cpp sim_scans.cpp LIBS s2m_surface s2m_preprocess s2m_sim)
s2m_add_test(surface_mls_test SOURCES mls_test.cpp sim_scans.cpp LIBS s2m_surface s2m_preprocess s2m_sim)
s2m_add_test(surface_mesh_finish_test SOURCES mesh_finish_test.cpp LIBS s2m_surface)
s2m_add_test(surface_decimate_test SOURCES decimate_test.cpp LIBS s2m_surface s2m_mesh)
s2m_add_test(surface_holes_test SOURCES holes_test.cpp LIBS s2m_surface s2m_mesh)
s2m_add_test(surface_colorize_test SOURCES colorize_test.cpp LIBS s2m_surface)
s2m_add_test(surface_color_pipeline_test SOURCES color_pipeline_test.cpp sim_scans.cpp
             LIBS s2m_surface s2m_export s2m_preprocess s2m_sim)
s2m_add_test(surface_quality_test SOURCES quality_test.cpp LIBS s2m_surface)
s2m_add_test(surface_advancing_front_test SOURCES advancing_front_test.cpp LIBS s2m_surface)
s2m_add_test(surface_stage_test SOURCES surface_stage_test.cpp sim_scans.cpp LIBS s2m_surface s2m_sim)
s2m_add_test(surface_open_scene_test SOURCES open_scene_test.cpp open_scenes.cpp LIBS s2m_surface s2m_mesh)
# Open room-scale scenes measured against their true surface: a program, not a ctest test.
add_executable(surface_open_scene_bench open_scene_bench.cpp open_scenes.cpp)
target_link_libraries(surface_open_scene_bench PRIVATE s2m_surface s2m_mesh OpenMP::OpenMP_CXX)
target_include_directories(surface_open_scene_bench PRIVATE ${PROJECT_SOURCE_DIR})
