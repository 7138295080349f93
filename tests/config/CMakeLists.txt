# tests for config
s2m_add_test(config_schema_test SOURCES schema_test.cpp LIBS s2m_config)
s2m_add_test(config_project_test SOURCES project_test.cpp LIBS s2m_config)
