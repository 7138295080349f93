add_executable(scan2mesh-config-doc config_doc.cpp)
target_link_libraries(scan2mesh-config-doc PRIVATE s2m_app)
