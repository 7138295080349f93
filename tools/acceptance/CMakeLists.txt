# Acceptance measurements on the real shared data: programs, not ctest tests (they take minutes).
add_executable(bunny_registration bunny_registration.cpp)
target_link_libraries(bunny_registration PRIVATE s2m_initial_alignment s2m_pairwise_icp s2m_preprocess)
