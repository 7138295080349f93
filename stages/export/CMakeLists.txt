# Export: the mesh in the formats the project lists (OpenMesh), written into the workspace.
# s2m_surface provides the paths of the surface stage's outputs, which are the export's inputs.
add_library(s2m_export export_stage.cpp)
target_link_libraries(s2m_export PUBLIC s2m_mesh s2m_config s2m_surface)
