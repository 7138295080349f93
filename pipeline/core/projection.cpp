#include "pipeline/core/projection.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "pipeline/core/math.h"
#include "pipeline/core/text.h"

namespace s2m {
namespace {

constexpr size_t kMinCells = 12;
// Fits read at most about this many cells or points, evenly spread (a 36 M-point terrestrial scan
// would otherwise hold several copies of itself); the counts they report are the full ones.
constexpr size_t kMaxFitSamples = 400000;
// A rational fit needs its cells' smallest principal spread at least this share of the largest,
// and its least-squares minimum this far below the next one (else other solutions fit as well).
constexpr double kMinThickness = 0.01;
constexpr double kMinEigenGap = 100;
// A LiDAR ring's elevations span less than this share of the gaps to the rings beside it.
constexpr double kMaxRingWidth = 0.5;
constexpr int kMinRingPoints = 32;  // the median ring's points

double wrap_angle(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

double median_of(std::vector<double> v) {
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  return v[m];
}

struct Cell {
  Eigen::Vector3d p;
  double col = 0, row = 0;
};

// RMS of the projection's pixel error over the cells; +inf when a cell does not project.
double rms_error(const SensorProjection& proj, const std::vector<Cell>& cells) {
  double sum = 0;
  for (const Cell& c : cells) {
    const std::optional<Eigen::Vector2d> uv = proj.project(c.p);
    if (!uv) return std::numeric_limits<double>::infinity();
    double du = uv->x() - c.col;
    if (proj.periodic) du -= proj.cols * std::round(du / proj.cols);
    sum += du * du + (uv->y() - c.row) * (uv->y() - c.row);
  }
  return std::sqrt(sum / static_cast<double>(cells.size()));
}

// One coordinate w = (a.x~) / (b.x~) by the algebraic least squares a.x~ - w b.x~ = 0 over
// normalised points and pixels (Hartley's conditioning). Returns [a; b] in the original frame
// with b.x~ > 0 on the cells, or nothing when the minimum is not unique.
std::optional<Eigen::Matrix<double, 2, 4>> fit_rational_axis(const std::vector<Cell>& cells, bool rows,
                                                             const Eigen::Matrix4d& normalise) {
  double mean = 0, spread = 0;
  for (const Cell& c : cells) mean += rows ? c.row : c.col;
  mean /= static_cast<double>(cells.size());
  for (const Cell& c : cells) spread += std::abs((rows ? c.row : c.col) - mean);
  spread = std::max(spread / static_cast<double>(cells.size()), 1e-12);
  Eigen::Matrix<double, 8, 8> ata = Eigen::Matrix<double, 8, 8>::Zero();
  for (const Cell& c : cells) {
    const Eigen::Vector4d x = normalise * c.p.homogeneous();
    const double w = ((rows ? c.row : c.col) - mean) / spread;
    Eigen::Matrix<double, 8, 1> r;
    r << x, -w * x;
    ata.selfadjointView<Eigen::Lower>().rankUpdate(r);
  }
  ata = ata.selfadjointView<Eigen::Lower>();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 8, 8>> eig(ata);
  const Eigen::Matrix<double, 8, 1> values = eig.eigenvalues();
  if (!(values(1) > kMinEigenGap * std::max(values(0), 0.0))) return std::nullopt;
  const Eigen::Matrix<double, 8, 1> h = eig.eigenvectors().col(0);
  // Back to pixels and the original frame: w = (a'.x') / (b'.x'), x' = N x~, pixel = spread w + mean.
  const Eigen::RowVector4d a = h.head<4>().transpose() * normalise;
  const Eigen::RowVector4d b = h.tail<4>().transpose() * normalise;
  Eigen::Matrix<double, 2, 4> ab;
  ab.row(0) = spread * a + mean * b;
  ab.row(1) = b;
  size_t positive = 0;
  for (const Cell& c : cells) positive += ab.row(1).dot(c.p.homogeneous()) > 0 ? 1 : 0;
  if (positive * 2 < cells.size()) ab = -ab;
  return ab;
}

ProjectionFit fit_rational(const std::vector<Cell>& cells, size_t valid, int rows, int cols) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Cell& c : cells) centroid += c.p;
  centroid /= static_cast<double>(cells.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Cell& c : cells) cov += (c.p - centroid) * (c.p - centroid).transpose();
  const Eigen::Vector3d spread = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues();
  if (!(spread(0) > kMinThickness * kMinThickness * spread(2)))
    return {std::nullopt, "rational: the points are too close to one plane to pin the projection"};
  const double scale = std::sqrt(3.0 * static_cast<double>(cells.size()) / std::max(cov.trace(), 1e-300));
  Eigen::Matrix4d normalise = Eigen::Matrix4d::Identity();
  normalise.topLeftCorner<3, 3>() *= scale;
  normalise.topRightCorner<3, 1>() = -scale * centroid;
  const auto u = fit_rational_axis(cells, false, normalise);
  const auto v = fit_rational_axis(cells, true, normalise);
  if (!u || !v) return {std::nullopt, "rational: the least-squares fit has no unique minimum"};
  SensorProjection proj;
  proj.kind = SensorProjection::Kind::kRational;
  proj.rows = rows;
  proj.cols = cols;
  proj.cells = valid;
  proj.rational.topRows<2>() = *u;
  proj.rational.bottomRows<2>() = *v;
  proj.rms_pixels = rms_error(proj, cells);
  return {proj, ""};
}

ProjectionFit fit_spherical(const std::vector<Cell>& cells, size_t valid, const std::vector<int32_t>& index,
                            const std::vector<Eigen::Vector3f>& points, int rows, int cols,
                            const Eigen::Vector3d& origin) {
  const auto azimuth = [&](const Eigen::Vector3d& p) {
    return std::atan2(p.y() - origin.y(), p.x() - origin.x());
  };
  const auto elevation = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d d = p - origin;
    return std::atan2(d.z(), std::hypot(d.x(), d.y()));
  };
  // Columns: the median azimuth step between horizontally adjacent cells (of every k-th row).
  std::vector<double> steps;
  const int row_step = static_cast<int>(
      std::max<size_t>(1, static_cast<size_t>(rows) * static_cast<size_t>(cols) / kMaxFitSamples));
  for (int r = 0; r < rows; r += row_step)
    for (int c = 0; c + 1 < cols; ++c) {
      const int32_t i = index[static_cast<size_t>(r) * cols + c];
      const int32_t j = index[static_cast<size_t>(r) * cols + c + 1];
      if (i >= 0 && j >= 0)
        steps.push_back(wrap_angle(azimuth(points[j].cast<double>()) - azimuth(points[i].cast<double>())));
    }
  if (steps.size() < kMinCells) return {std::nullopt, "spherical: too few horizontally adjacent cells"};
  const double step = median_of(steps);
  if (!(std::abs(step) > 1e-9)) return {std::nullopt, "spherical: the columns do not turn in azimuth"};
  SensorProjection proj;
  proj.kind = SensorProjection::Kind::kSpherical;
  proj.rows = rows;
  proj.cols = cols;
  proj.cells = valid;
  proj.origin = origin;
  proj.col_scale = 1 / step;
  proj.col_offset = 0.5 * (cols - 1);
  proj.periodic = std::abs(proj.col_scale) * 2 * kPi >= cols - 1;
  // azimuth0: the circular mean of each cell's azimuth at the middle column.
  double s = 0, c = 0;
  for (const Cell& cell : cells) {
    const double a = azimuth(cell.p) - (cell.col - proj.col_offset) * step;
    s += std::sin(a);
    c += std::cos(a);
  }
  proj.azimuth0 = std::atan2(s, c);
  // Rows: each row's median elevation, rows without cells interpolated, strictly monotone.
  std::vector<std::vector<double>> per_row(static_cast<size_t>(rows));
  for (const Cell& cell : cells) per_row[static_cast<size_t>(cell.row)].push_back(elevation(cell.p));
  std::vector<int> known;
  proj.row_elevation.assign(static_cast<size_t>(rows), 0);
  for (int r = 0; r < rows; ++r)
    if (!per_row[static_cast<size_t>(r)].empty()) {
      proj.row_elevation[static_cast<size_t>(r)] = median_of(per_row[static_cast<size_t>(r)]);
      known.push_back(r);
    }
  if (known.size() < 2 && rows > 1) return {std::nullopt, "spherical: fewer than two rows hold cells"};
  for (int r = 0; r < rows; ++r) {
    if (!per_row[static_cast<size_t>(r)].empty()) continue;
    // Linear through the nearest known rows on either side (or the two nearest at an end).
    auto hi = std::lower_bound(known.begin(), known.end(), r);
    if (hi == known.end()) --hi;
    if (hi == known.begin()) ++hi;
    const int r0 = *(hi - 1), r1 = *hi;
    const double e0 = proj.row_elevation[static_cast<size_t>(r0)],
                 e1 = proj.row_elevation[static_cast<size_t>(r1)];
    proj.row_elevation[static_cast<size_t>(r)] = e0 + (e1 - e0) * (r - r0) / (r1 - r0);
  }
  if (rows > 1) {
    const bool up = proj.row_elevation[1] > proj.row_elevation[0];
    for (int r = 0; r + 1 < rows; ++r) {
      const double d =
          proj.row_elevation[static_cast<size_t>(r) + 1] - proj.row_elevation[static_cast<size_t>(r)];
      if (up ? !(d > 0) : !(d < 0)) return {std::nullopt, "spherical: the rows' elevations are not monotone"};
    }
  }
  proj.rms_pixels = rms_error(proj, cells);
  return {proj, ""};
}

// The continuous row of `elevation` in a monotone table: linear between rows, and up to half a row
// beyond either end.
std::optional<double> row_of(const std::vector<double>& table, double elevation) {
  const size_t n = table.size();
  if (n == 1) return std::abs(elevation - table[0]) <= 1e-3 ? std::optional<double>(0.0) : std::nullopt;
  const bool up = table[1] > table[0];
  const auto below = [&](double a, double b) { return up ? a < b : a > b; };
  // The segment [lo, lo + 1] holding the elevation, or the end segment it lies beyond.
  size_t lo = 0;
  if (below(table[n - 1], elevation)) {
    lo = n - 2;
  } else if (!below(elevation, table[0])) {
    size_t hi = n - 1;
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      (below(elevation, table[mid]) ? hi : lo) = mid;
    }
  }
  const double row = static_cast<double>(lo) + (elevation - table[lo]) / (table[lo + 1] - table[lo]);
  if (row < -0.5 || row > static_cast<double>(n) - 0.5) return std::nullopt;
  return row;
}

}  // namespace

std::optional<Eigen::Vector2d> SensorProjection::project(const Eigen::Vector3d& p) const {
  double u = 0, v = 0;
  if (kind == Kind::kRational) {
    const Eigen::Vector4d x = rational * p.homogeneous();
    if (!(x(1) > 0) || !(x(3) > 0)) return std::nullopt;
    u = x(0) / x(1);
    v = x(2) / x(3);
  } else {
    const Eigen::Vector3d d = p - origin;
    if (d.x() == 0 && d.y() == 0) return std::nullopt;
    u = col_scale * wrap_angle(std::atan2(d.y(), d.x()) - azimuth0) + col_offset;
    if (periodic) u -= cols * std::floor((u + 0.5) / cols);
    const std::optional<double> row = row_of(row_elevation, std::atan2(d.z(), std::hypot(d.x(), d.y())));
    if (!row) return std::nullopt;
    v = *row;
  }
  if (!(u >= -0.5 && u < cols - 0.5 && v >= -0.5 && v < rows - 0.5)) return std::nullopt;
  return Eigen::Vector2d(u, v);
}

SensorProjection SensorProjection::shifted(const Eigen::Vector3d& offset) const {
  SensorProjection out = *this;
  if (kind == Kind::kRational) {
    // a.(x_local + offset, 1) = (a_xyz, a_w + a_xyz . offset) . (x_local, 1).
    out.rational.col(3) += rational.leftCols<3>() * offset;
  } else {
    out.origin = origin - offset;
  }
  return out;
}

std::string SensorProjection::to_text() const {
  std::ostringstream out;
  out.precision(17);
  out << "projection " << (kind == Kind::kRational ? "rational" : "spherical") << ' ' << rows << ' ' << cols
      << ' ' << cells << ' ' << rms_pixels;
  if (kind == Kind::kRational) {
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) out << ' ' << rational(r, c);
  } else {
    out << ' ' << origin.x() << ' ' << origin.y() << ' ' << origin.z() << ' ' << azimuth0 << ' ' << col_scale
        << ' ' << col_offset << ' ' << (periodic ? 1 : 0);
    for (const double e : row_elevation) out << ' ' << e;
  }
  return out.str();
}

std::string SensorProjection::brief() const {
  std::ostringstream out;
  out.precision(2);
  out << (kind == Kind::kRational ? "rational" : "spherical") << ", " << rms_pixels << " px RMS over "
      << cells << " cells";
  return out.str();
}

SensorProjection SensorProjection::parse(const std::string& words) {
  const std::vector<std::string_view> w = split_words(words);
  const auto number = [&](size_t i) {
    if (i >= w.size()) throw std::invalid_argument("projection: too few values");
    double v = 0;
    if (!parse_number(w[i], &v) || !std::isfinite(v))
      throw std::invalid_argument("projection: bad number '" + std::string(w[i]) + "'");
    return v;
  };
  if (w.size() < 6 || w[0] != "projection")
    throw std::invalid_argument("projection: expected 'projection KIND ROWS COLS CELLS RMS ...'");
  SensorProjection p;
  if (w[1] == "rational") {
    p.kind = Kind::kRational;
  } else if (w[1] == "spherical") {
    p.kind = Kind::kSpherical;
  } else {
    throw std::invalid_argument("projection: kind '" + std::string(w[1]) + "' is not rational or spherical");
  }
  const double rows = number(2), cols = number(3), cells = number(4);
  if (rows < 1 || cols < 1 || rows > 1e7 || cols > 1e7 || rows != std::floor(rows) ||
      cols != std::floor(cols) || cells < 0 || cells > 1e15)
    throw std::invalid_argument(
        "projection: rows and cols must be whole, in [1, 1e7], and cells in [0, 1e15]");
  p.rows = static_cast<int>(rows);
  p.cols = static_cast<int>(cols);
  p.cells = static_cast<size_t>(cells);
  p.rms_pixels = number(5);
  size_t at = 6;
  if (p.kind == Kind::kRational) {
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) p.rational(r, c) = number(at++);
  } else {
    p.origin = Eigen::Vector3d(number(6), number(7), number(8));
    p.azimuth0 = number(9);
    p.col_scale = number(10);
    p.col_offset = number(11);
    p.periodic = number(12) != 0;
    at = 13;
    for (int r = 0; r < p.rows; ++r) p.row_elevation.push_back(number(at++));
    if (!(p.col_scale != 0)) throw std::invalid_argument("projection: spherical column scale is 0");
  }
  if (at != w.size()) throw std::invalid_argument("projection: too many values");
  return p;
}

ProjectionFit fit_projection(const std::vector<Eigen::Vector3f>& points, int rows, int cols,
                             const std::vector<int32_t>& index, const Eigen::Vector3d& origin,
                             double max_rms_pixels) {
  size_t valid = 0;
  for (const int32_t i : index) valid += i >= 0 ? 1 : 0;
  if (valid < kMinCells)
    return {std::nullopt, "fewer than " + std::to_string(kMinCells) + " valid grid cells"};
  const size_t stride = std::max<size_t>(1, (valid + kMaxFitSamples - 1) / kMaxFitSamples);
  std::vector<Cell> cells;
  size_t seen = 0;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const int32_t i = index[static_cast<size_t>(r) * cols + c];
      if (i >= 0 && seen++ % stride == 0)
        cells.push_back({points[static_cast<size_t>(i)].cast<double>(), double(c), double(r)});
    }
  ProjectionFit rational = fit_rational(cells, valid, rows, cols);
  ProjectionFit spherical = fit_spherical(cells, valid, index, points, rows, cols, origin);
  const double ra = rational.projection ? rational.projection->rms_pixels : INFINITY;
  const double sp = spherical.projection ? spherical.projection->rms_pixels : INFINITY;
  ProjectionFit& best = sp < ra ? spherical : rational;
  if (!best.projection) return {std::nullopt, rational.failure + "; " + spherical.failure};
  if (!(best.projection->rms_pixels <= max_rms_pixels)) {
    std::ostringstream why;
    why.precision(3);
    why << "the best fit (" << (sp < ra ? "spherical" : "rational") << ") is off by "
        << best.projection->rms_pixels << " px RMS, above " << max_rms_pixels << " px";
    return {std::nullopt, why.str()};
  }
  return best;
}

ProjectionFit fit_ring_projection(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& origin,
                                  double max_rms_pixels) {
  struct Polar {
    double elevation, azimuth;
  };
  // Every k-th point: in a file in firing order each ring keeps every k-th of its points, and the
  // azimuth step found between them is k times the sensor's.
  const size_t stride = std::max<size_t>(1, (points.size() + kMaxFitSamples - 1) / kMaxFitSamples);
  std::vector<Polar> polar;
  polar.reserve(points.size() / stride + 1);
  for (size_t k = 0; k < points.size(); k += stride) {
    const Eigen::Vector3d d = points[k].cast<double>() - origin;
    const double flat = std::hypot(d.x(), d.y());
    if (flat > 0) polar.push_back({std::atan2(d.z(), flat), std::atan2(d.y(), d.x())});
  }
  if (polar.size() < kMinCells)
    return {std::nullopt, "rings: fewer than " + std::to_string(kMinCells) + " points"};
  std::sort(polar.begin(), polar.end(), [](const Polar& a, const Polar& b) {
    return a.elevation > b.elevation || (a.elevation == b.elevation && a.azimuth < b.azimuth);
  });
  // The gaps between consecutive elevations, highest first: the between-ring gaps are the few
  // largest, far above every gap inside a ring.
  const size_t n = polar.size();
  std::vector<double> gaps(n - 1);
  for (size_t i = 0; i + 1 < n; ++i) gaps[i] = polar[i].elevation - polar[i + 1].elevation;
  std::vector<double> sorted = gaps;
  std::sort(sorted.begin(), sorted.end(), std::greater<double>());
  const size_t max_rings = std::min<size_t>(4096, n / 4);
  size_t splits = 0;
  double best_ratio = 0;
  for (size_t k = 1; k < max_rings && k < sorted.size(); ++k) {
    if (!(sorted[k] > 0)) {
      if (sorted[k - 1] > 0) splits = k, best_ratio = INFINITY;
      break;
    }
    const double ratio = sorted[k - 1] / sorted[k];
    if (ratio > best_ratio) best_ratio = ratio, splits = k;
  }
  if (splits == 0 || best_ratio < kRingGapRatio) {
    std::ostringstream why;
    why.precision(3);
    why << "rings: the elevations fall into no rings (largest gap jump " << best_ratio << " x, below "
        << kRingGapRatio << " x)";
    return {std::nullopt, why.str()};
  }
  const double threshold = sorted[splits - 1];
  SensorProjection proj;
  proj.kind = SensorProjection::Kind::kSpherical;
  proj.origin = origin;
  proj.periodic = true;
  std::vector<size_t> ring_of(n);
  std::vector<double> ring;
  std::vector<double> steps;
  size_t begin = 0;
  for (size_t i = 0; i < n; ++i) {
    if (i + 1 < n && gaps[i] < threshold) continue;
    // Ring [begin, i]: thin against the gaps around it, its median elevation, and the azimuth gaps
    // between its neighbours.
    const double around = std::min(begin > 0 ? gaps[begin - 1] : INFINITY, i + 1 < n ? gaps[i] : INFINITY);
    if (!(polar[begin].elevation - polar[i].elevation < kMaxRingWidth * around))
      return {std::nullopt,
              "rings: the elevations fall into no rings (a ring as wide as the gaps around it)"};
    for (size_t j = begin; j <= i; ++j)
      ring.push_back(polar[j].elevation), ring_of[j] = proj.row_elevation.size();
    proj.row_elevation.push_back(median_of(ring));
    ring.clear();
    std::vector<double> azimuths;
    for (size_t j = begin; j <= i; ++j) azimuths.push_back(polar[j].azimuth);
    std::sort(azimuths.begin(), azimuths.end());
    for (size_t j = 1; j < azimuths.size(); ++j)
      if (azimuths[j] > azimuths[j - 1]) steps.push_back(azimuths[j] - azimuths[j - 1]);
    begin = i + 1;
  }
  if (proj.row_elevation.size() < 2) return {std::nullopt, "rings: fewer than two rings"};
  // A beam sweeps a full turn of points; a camera's pixels at one radius from its axis (which
  // share an elevation) are a handful.
  std::vector<double> sizes(proj.row_elevation.size(), 0);
  for (const size_t r : ring_of) sizes[r] += 1;
  if (median_of(sizes) < kMinRingPoints)
    return {std::nullopt, "rings: the median ring holds " +
                              std::to_string(static_cast<int>(median_of(sizes))) +
                              " points, fewer than a beam's sweep (" + std::to_string(kMinRingPoints) + ")"};
  if (steps.empty()) return {std::nullopt, "rings: no two points of a ring differ in azimuth"};
  const double step = median_of(steps) / static_cast<double>(stride);
  proj.cols = std::max(1, static_cast<int>(std::lround(2 * kPi / step)));
  proj.col_scale = proj.cols / (2 * kPi);
  proj.rows = static_cast<int>(proj.row_elevation.size());
  proj.cells = points.size();
  // The residual is the rows' (a ring's points against their row); columns have no cells to miss.
  double sum = 0;
  for (size_t i = 0; i < n; ++i) {
    const std::optional<double> row = row_of(proj.row_elevation, polar[i].elevation);
    const double d = row ? *row - static_cast<double>(ring_of[i]) : 1.0;
    sum += d * d;
  }
  proj.rms_pixels = std::sqrt(sum / static_cast<double>(n));
  if (!(proj.rms_pixels <= max_rms_pixels)) {
    std::ostringstream why;
    why.precision(3);
    why << "rings: the points lie " << proj.rms_pixels << " rows RMS off their rings, above "
        << max_rms_pixels;
    return {std::nullopt, why.str()};
  }
  return {proj, ""};
}

}  // namespace s2m
