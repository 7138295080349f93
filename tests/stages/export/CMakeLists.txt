# Export stage tests.
s2m_add_test(stages_export_test SOURCES export_stage_test.cpp LIBS s2m_export)
