# Finds FLANN's C++ headers and the lz4 library its headers use. Debian's flann.pc requires
# hdf5.pc, which is not installed with libflann-dev, so pkg-config cannot be relied on.
find_path(FLANN_INCLUDE_DIR flann/flann.hpp)
find_library(LZ4_LIBRARY lz4)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(FLANN REQUIRED_VARS FLANN_INCLUDE_DIR LZ4_LIBRARY)
if(FLANN_FOUND AND NOT TARGET FLANN::FLANN)
  add_library(FLANN::FLANN INTERFACE IMPORTED)
  set_target_properties(FLANN::FLANN PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${FLANN_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${LZ4_LIBRARY}")
endif()
