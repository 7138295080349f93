// One scan's initial-alignment features as a workspace file (initial_alignment/features/<scan>.bin),
// so the jobs of a scale-out read them instead of computing them again (docs/scale-out.md).
#pragma once

#include <string>

#include "stages/initial_alignment/initial_alignment.h"

namespace s2m::align {

// Little-endian binary: a magic line, then each array as a 64-bit count and its raw values, so a
// read gives back exactly the values written. Timings are not stored (the file's bytes depend on
// the scan and the options only). Written atomically.
// `key` (one line, no newline) names what the features were computed from, so that a later run
// can tell whether they still hold (feature_key in the stage adapter).
void write_scan_features(const std::string& path, const ScanFeatures& features, const std::string& key);
// Rebuilds the descriptor index when the file holds descriptors. Throws IoError naming the file
// for a missing, foreign or cut file.
ScanFeatures read_scan_features(const std::string& path);
// The key a features file was written with; "" when there is no readable file.
std::string read_scan_features_key(const std::string& path);

}  // namespace s2m::align
