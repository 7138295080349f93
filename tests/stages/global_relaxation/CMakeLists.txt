# tests for stages/global_relaxation
s2m_add_test(stages_global_relaxation_pose_graph_test SOURCES pose_graph_test.cpp LIBS s2m_relax)
