# One folder per stage, in pipeline order.
add_subdirectory(preprocess)
add_subdirectory(initial_alignment)
add_subdirectory(pairwise_icp)
add_subdirectory(global_relaxation)
add_subdirectory(surface)
add_subdirectory(export)
