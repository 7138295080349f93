// Numbers written for people: a length in the unit that suits its size (0.26 mm, not 0.000258413
// with units m), angles in degrees, times in s, min or h, memory in MB or GB, counts grouped.
#pragma once

#include <cstddef>
#include <string>

namespace s2m {

// `significant` digits, plain decimal notation (never an exponent): 0.258, 12.3, 1234.
std::string significant(double value, int significant = 3);

// A length given in `units` (a project's `units:`): in µm, mm, m or km, whichever keeps it
// readable (mm from 10 µm up to 1 m). A unit that is not a length (metres_per_unit) stays as
// given: "0.0123 units".
std::string readable_length(double value, const std::string& units);

// "0.148°".
std::string readable_angle(double degrees);

// "0.03 s", "12.4 s", "5 min 39 s", "2 h 05 min".
std::string readable_duration(double seconds);

// Resident memory given in MiB: "277 MB", "2.73 GB".
std::string readable_memory(double mib);

// "362,272".
std::string readable_count(size_t n);

// "42.1 %" for a share 0..1.
std::string readable_percent(double share);

}  // namespace s2m
