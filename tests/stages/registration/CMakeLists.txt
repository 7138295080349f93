# End-to-end registration tests: simulated scans -> preprocess -> initial_alignment -> pairwise_icp.
s2m_add_test(registration_test SOURCES registration_test.cpp
  LIBS s2m_initial_alignment s2m_pairwise_icp s2m_sim)
s2m_add_test(lidar_pair_test SOURCES lidar_pair_test.cpp
  LIBS s2m_initial_alignment s2m_pairwise_icp)
