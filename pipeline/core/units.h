// The length units a project may state (`units:`), and the scale between two of them.
#pragma once

#include <optional>
#include <string>

namespace s2m {

// Metres per unit for "um", "mm", "cm", "dm", "m", "km", "in" and "ft"; nullopt for any other text
// (the project's units are then only a label).
std::optional<double> metres_per_unit(const std::string& unit);

// The factor that turns lengths in `from` into lengths in `to`; nullopt when either is not a
// known length unit.
std::optional<double> unit_scale(const std::string& from, const std::string& to);

// "um, mm, cm, dm, m, km, in, ft": the known units, for messages.
const char* known_length_units();

}  // namespace s2m
