# tests for stages/pairwise_icp
s2m_add_test(stages_pairwise_icp_test SOURCES icp_test.cpp LIBS s2m_pairwise_icp)
s2m_add_test(stages_pairwise_icp_degeneracy_test SOURCES degeneracy_test.cpp LIBS s2m_pairwise_icp s2m_sim)
