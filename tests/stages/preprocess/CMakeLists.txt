# tests for stages/preprocess
s2m_add_test(stages_preprocess_test SOURCES preprocess_test.cpp LIBS s2m_preprocess s2m_sim)
