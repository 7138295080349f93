s2m_add_test(app_runner_test SOURCES runner_test.cpp LIBS s2m_engine)

add_test(NAME app_cli_e2e
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_e2e_test.sh $<TARGET_FILE:scan2mesh> $<TARGET_FILE:scan2mesh-sim>
          ${PROJECT_BINARY_DIR}/test-scratch/cli_e2e)

# Misuse and faults: locking, exit codes, validate's checks, signals, damaged manifest, stale export.
add_test(NAME app_cli_reliability
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_reliability_test.sh $<TARGET_FILE:scan2mesh> $<TARGET_FILE:scan2mesh-sim>
          ${PROJECT_BINARY_DIR}/test-scratch/cli_reliability)

s2m_add_test(app_config_doc_test SOURCES config_doc_test.cpp LIBS s2m_app)
s2m_add_test(app_mesh_evaluation_test SOURCES mesh_evaluation_test.cpp LIBS s2m_app)

# The real bunny through registration and the pose graph (relaxation acceptance; about a minute).
add_test(NAME app_bunny_relaxation
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bunny_relaxation_test.sh $<TARGET_FILE:scan2mesh>
          $<TARGET_FILE:bunny_relaxation> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test-scratch/bunny_relaxation)
set_tests_properties(app_bunny_relaxation PROPERTIES SKIP_RETURN_CODE 77 ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")

# coordinate_offset end to end: simulated scans at UTM coordinates against the same near the origin.
s2m_add_test(app_coordinate_offset_test SOURCES coordinate_offset_test.cpp LIBS s2m_app s2m_sim)
# The project's model: scans fitted to a mesh by features or from given poses (~25 s).
s2m_add_test(app_model_fit_test SOURCES model_fit_test.cpp LIBS s2m_app s2m_sim)

# Simulated LiDAR street and symmetric corridor without poses: right, or never silently wrong (~45 s).
add_test(NAME app_lidar_sequences
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/lidar_sequences_test.sh $<TARGET_FILE:scan2mesh> $<TARGET_FILE:scan2mesh-sim>
          ${PROJECT_BINARY_DIR}/test-scratch/lidar_sequences)

# Our meshes as Open3D reads them: colours from PLY and OBJ, quality fields through the tensor API.
add_test(NAME app_open3d_readback
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/open3d_readback_test.py $<TARGET_FILE:scan2mesh>
          $<TARGET_FILE:scan2mesh-sim> ${PROJECT_BINARY_DIR}/test-scratch/open3d_readback)
set_tests_properties(app_open3d_readback PROPERTIES SKIP_RETURN_CODE 77)

# The project through Snakemake against scan2mesh run: same bytes, same stale jobs (~30 s).
add_test(NAME app_workflow
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/workflow_test.sh $<TARGET_FILE:scan2mesh> $<TARGET_FILE:scan2mesh-sim>
          ${PROJECT_BINARY_DIR}/test-scratch/workflow)
set_tests_properties(app_workflow PROPERTIES SKIP_RETURN_CODE 77)

# A one-node Slurm on this machine and the same project through `snakemake --slurm` (root; it
# starts daemons, so it is no ctest): cmake --build build --target slurm_test.
add_custom_target(slurm_test
  COMMAND bash ${PROJECT_SOURCE_DIR}/tools/slurm-local.sh ${PROJECT_BINARY_DIR} ${PROJECT_BINARY_DIR}/test-scratch/slurm
  DEPENDS scan2mesh scan2mesh-sim
  USES_TERMINAL)
