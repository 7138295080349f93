# tests for stages/initial_alignment
s2m_add_test(keypoints_test SOURCES keypoints_test.cpp LIBS s2m_align s2m_sim)
s2m_add_test(fpfh_test SOURCES fpfh_test.cpp LIBS s2m_align s2m_sim)
s2m_add_test(matching_test SOURCES matching_test.cpp LIBS s2m_align s2m_sim)
s2m_add_test(sample_consensus_test SOURCES sample_consensus_test.cpp LIBS s2m_align s2m_sim)
s2m_add_test(multistart_test SOURCES multistart_test.cpp LIBS s2m_align s2m_sim)
s2m_add_test(refine_test SOURCES refine_test.cpp LIBS s2m_align s2m_sim)
s2m_add_test(initial_alignment_test SOURCES initial_alignment_test.cpp LIBS s2m_align s2m_sim)
s2m_add_test(initial_alignment_stage_test SOURCES initial_alignment_stage_test.cpp LIBS s2m_initial_alignment)
