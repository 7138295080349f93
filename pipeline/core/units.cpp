// The table of length units (SI prefixes of the metre, and the international inch and foot).
#include "pipeline/core/units.h"

#include <map>

namespace s2m {

namespace {

const std::map<std::string, double>& table() {
  static const std::map<std::string, double> t = {{"um", 1e-6}, {"mm", 1e-3}, {"cm", 1e-2},   {"dm", 0.1},
                                                  {"m", 1.0},   {"km", 1e3},  {"in", 0.0254}, {"ft", 0.3048}};
  return t;
}

}  // namespace

std::optional<double> metres_per_unit(const std::string& unit) {
  const auto it = table().find(unit);
  if (it == table().end()) return std::nullopt;
  return it->second;
}

std::optional<double> unit_scale(const std::string& from, const std::string& to) {
  const std::optional<double> a = metres_per_unit(from), b = metres_per_unit(to);
  if (!a || !b) return std::nullopt;
  return *a / *b;
}

const char* known_length_units() { return "um, mm, cm, dm, m, km, in, ft"; }

}  // namespace s2m
