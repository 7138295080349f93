# Acceptance measurements on the real shared data: programs, not ctest tests (they take minutes).
add_executable(bunny_registration bunny_registration.cpp)
target_link_libraries(bunny_registration PRIVATE s2m_initial_alignment s2m_pairwise_icp s2m_preprocess)
add_executable(bunny_surface bunny_surface.cpp)
target_link_libraries(bunny_surface PRIVATE s2m_surface s2m_mesh)

# Relaxation: the bunny's poses after the graph solve and multiview ICP, false closures injected.
add_executable(bunny_relaxation bunny_relaxation.cpp)
target_link_libraries(bunny_relaxation PRIVATE s2m_global_relaxation s2m_pairwise_icp)
