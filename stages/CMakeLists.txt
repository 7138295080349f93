# One folder per stage, in pipeline order.
add_subdirectory(preprocess)
