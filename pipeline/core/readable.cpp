// Readable numbers: the unit choice and the digit rules in one place for the CLI and the report.
#include "pipeline/core/readable.h"

#include <cmath>
#include <cstdio>

#include "pipeline/core/units.h"

namespace s2m {

namespace {

std::string printf_fixed(double value, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, value);
  return buf;
}

// Decimals that give `significant` digits to `value` (0 when it has that many before the point).
int decimals_for(double value, int significant) {
  if (value == 0 || !std::isfinite(value)) return 0;
  const int magnitude = static_cast<int>(std::floor(std::log10(std::fabs(value))));
  const int decimals = significant - 1 - magnitude;
  return decimals < 0 ? 0 : (decimals > 12 ? 12 : decimals);
}

}  // namespace

std::string significant(double value, int digits) {
  if (!std::isfinite(value)) return std::isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf");
  int decimals = decimals_for(value, digits);
  // Rounding can add a digit before the point (9.996 -> 10.0): recount on the rounded value.
  const double rounded = std::stod(printf_fixed(value, decimals));
  if (rounded != 0) decimals = decimals_for(rounded, digits);
  return printf_fixed(value, decimals);
}

std::string readable_length(double value, const std::string& units) {
  const auto per_unit = metres_per_unit(units);
  if (!per_unit) return significant(value) + " " + units;
  const double metres = value * *per_unit;
  const double size = std::fabs(metres);
  if (size == 0) return "0 mm";
  // The thresholds apply to the value as it will be printed, so 999.96 mm becomes 1.00 m.
  const auto rounded = [](double v) { return std::fabs(std::stod(significant(v))); };
  if (!std::isfinite(size)) return significant(metres) + " m";
  if (rounded(metres * 1e3) < 1e-2) return significant(metres * 1e6) + " \u00b5m";
  if (rounded(metres * 1e3) < 1e3) return significant(metres * 1e3) + " mm";
  if (rounded(metres) < 1e3) return significant(metres) + " m";
  return significant(metres * 1e-3) + " km";
}

std::string readable_angle(double degrees) { return significant(degrees) + "\u00b0"; }

std::string readable_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return significant(seconds) + " s";
  if (seconds < 59.95) {
    if (seconds < 0.01) return significant(seconds, 1) + " s";
    return printf_fixed(seconds, seconds < 10 ? 2 : 1) + " s";
  }
  const long whole = std::lround(seconds);
  char buf[48];
  if (whole < 3600) {
    std::snprintf(buf, sizeof buf, "%ld min %02ld s", whole / 60, whole % 60);
  } else {
    const long minutes = (whole + 30) / 60;
    std::snprintf(buf, sizeof buf, "%ld h %02ld min", minutes / 60, minutes % 60);
  }
  return buf;
}

std::string readable_memory(double mib) {
  if (mib < 1000) return significant(mib) + " MB";
  return significant(mib / 1024) + " GB";
}

std::string readable_count(size_t n) {
  std::string digits = std::to_string(n);
  for (int i = static_cast<int>(digits.size()) - 3; i > 0; i -= 3) digits.insert(static_cast<size_t>(i), ",");
  return digits;
}

std::string readable_percent(double share) {
  // One decimal, more when it would round a share short of 1 up to 100 % (or above 0 down to 0).
  const double percent = 100 * share;
  int decimals = 1;
  while (decimals < 4 && ((share < 1 && std::stod(printf_fixed(percent, decimals)) >= 100) ||
                          (share > 0 && std::stod(printf_fixed(percent, decimals)) <= 0))) {
    ++decimals;
  }
  return printf_fixed(percent, decimals) + " %";
}

}  // namespace s2m
