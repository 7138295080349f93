# tests for core
s2m_add_test(core_ply_test SOURCES ply_test.cpp LIBS s2m_core)
s2m_add_test(core_scan_io_test SOURCES scan_io_test.cpp LIBS s2m_core)
s2m_add_test(core_conf_test SOURCES conf_test.cpp LIBS s2m_core)
s2m_add_test(core_files_test SOURCES files_test.cpp LIBS s2m_core)
s2m_add_test(core_kdtree_test SOURCES kdtree_test.cpp LIBS s2m_core)
s2m_add_test(core_pairs_test SOURCES pairs_test.cpp LIBS s2m_core)
s2m_add_test(core_pose_graph_test SOURCES pose_graph_test.cpp LIBS s2m_core)
