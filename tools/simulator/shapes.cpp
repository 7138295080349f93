// Analytic shapes: exact distance/normal functions and watertight tessellations with a measured
// sag bound. Sphere, rounded box and blob share one construction (a lattice on a cube mapped
// onto the surface), so seams are shared vertices, never cracks.
#include "tools/simulator/shapes.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "pipeline/core/math.h"

namespace s2m {

namespace {

// ---------------------------------------------------------------------------------------------
// Blob: harmonic polynomials of degree 1..3 (unnormalised). Only their values on the unit sphere
// and the tangential part of their gradients matter.

void blob_basis(const Eigen::Vector3d& d, std::array<double, kBlobTerms>* value,
                std::array<Eigen::Vector3d, kBlobTerms>* gradient) {
  const double x = d.x(), y = d.y(), z = d.z();
  *value = {x,
            y,
            z,
            x * y,
            y * z,
            z * x,
            x * x - y * y,
            3 * z * z - 1,
            x * (x * x - 3 * y * y),
            y * (3 * x * x - y * y),
            x * y * z,
            z * (5 * z * z - 3),
            x * (5 * z * z - 1),
            y * (5 * z * z - 1),
            z * (x * x - y * y)};
  if (gradient == nullptr) return;
  *gradient = {Eigen::Vector3d(1, 0, 0),
               Eigen::Vector3d(0, 1, 0),
               Eigen::Vector3d(0, 0, 1),
               Eigen::Vector3d(y, x, 0),
               Eigen::Vector3d(0, z, y),
               Eigen::Vector3d(z, 0, x),
               Eigen::Vector3d(2 * x, -2 * y, 0),
               Eigen::Vector3d(0, 0, 6 * z),
               Eigen::Vector3d(3 * x * x - 3 * y * y, -6 * x * y, 0),
               Eigen::Vector3d(6 * x * y, 3 * x * x - 3 * y * y, 0),
               Eigen::Vector3d(y * z, x * z, x * y),
               Eigen::Vector3d(0, 0, 15 * z * z - 3),
               Eigen::Vector3d(5 * z * z - 1, 0, 10 * x * z),
               Eigen::Vector3d(0, 5 * z * z - 1, 10 * y * z),
               Eigen::Vector3d(2 * x * z, -2 * y * z, x * x - y * y)};
}

// Upper bounds of |P_k| on the unit sphere, used to prove the blob radius stays positive.
constexpr std::array<double, kBlobTerms> kBlobBasisMax{1.0, 1.0, 1.0,    0.5, 0.5,  0.5,  1.0,  2.0,
                                                       1.0, 1.0, 0.1925, 2.0, 1.38, 1.38, 0.385};

// g(d) = sum c_k P_k(d) and, optionally, its gradient.
double blob_g(const ShapeParams& p, const Eigen::Vector3d& d, Eigen::Vector3d* grad) {
  std::array<double, kBlobTerms> v;
  std::array<Eigen::Vector3d, kBlobTerms> g;
  blob_basis(d, &v, grad ? &g : nullptr);
  double sum = 0;
  if (grad) grad->setZero();
  for (int k = 0; k < kBlobTerms; ++k) {
    sum += p.blob_coefficients[k] * v[k];
    if (grad) *grad += p.blob_coefficients[k] * g[k];
  }
  return sum;
}

// F(q) = |q| - r(q/|q|) and its gradient at q (q != 0).
double blob_implicit(const ShapeParams& p, const Eigen::Vector3d& q, Eigen::Vector3d* grad) {
  const double len = q.norm();
  const Eigen::Vector3d d = q / len;
  Eigen::Vector3d gg;
  const double g = blob_g(p, d, &gg);
  // d/dq g(q/|q|) = (I - d d^T) grad g(d) / |q|: only the tangential part of grad g matters.
  const Eigen::Vector3d tangential = gg - d * d.dot(gg);
  *grad = d - (p.blob_radius / len) * tangential;
  return len - p.blob_radius * (1.0 + g);
}

// ---------------------------------------------------------------------------------------------
// Cube lattice: the surface of the parameter cube [-E, E] (per axis E = e + rho) sampled on a
// per-axis coordinate table; each lattice point is mapped onto the surface by `map`.

// Coordinates along one axis, from -E to +E: `curved` steps on each end, warped so that the
// normal angle of the rounded part advances uniformly (tan), and `flat` steps across [-e, e].
std::vector<double> axis_coordinates(double e, double rho, int curved, int flat) {
  std::vector<double> upper;  // 0 .. E, mirrored below so the table is exactly symmetric
  if (flat == 0) {
    upper.push_back(0.0);
  } else {
    // The non-negative points of -e + 2e i / flat, i = 0..flat (0 itself when flat is even).
    for (int i = (flat + 1) / 2; i <= flat; ++i) upper.push_back(e * (2.0 * i - flat) / flat);
  }
  for (int i = 1; i < curved; ++i) upper.push_back(e + rho * std::tan(kPi / 4 * i / curved));
  upper.push_back(e + rho);
  std::vector<double> c;
  const bool has_zero = upper.front() == 0.0;
  for (size_t i = upper.size(); i-- > (has_zero ? 1u : 0u);) c.push_back(-upper[i]);
  for (double u : upper) c.push_back(u);
  return c;
}

TriangleMesh cube_lattice_mesh(const std::array<std::vector<double>, 3>& coords,
                               const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& map) {
  const int n[3] = {static_cast<int>(coords[0].size()) - 1, static_cast<int>(coords[1].size()) - 1,
                    static_cast<int>(coords[2].size()) - 1};
  TriangleMesh mesh;
  std::unordered_map<int64_t, int> index_of;
  auto vertex = [&](int i, int j, int k) {
    const int64_t key = (static_cast<int64_t>(i) * (n[1] + 1) + j) * (n[2] + 1) + k;
    auto it = index_of.find(key);
    if (it != index_of.end()) return it->second;
    const int id = static_cast<int>(mesh.vertices.size());
    mesh.vertices.push_back(map(Eigen::Vector3d(coords[0][i], coords[1][j], coords[2][k])));
    index_of.emplace(key, id);
    return id;
  };
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3, c = (a + 2) % 3;  // (a, b, c) cyclic: e_b x e_c = e_a
    for (int side = 0; side < 2; ++side) {
      const int ia = side == 0 ? 0 : n[a];
      for (int ib = 0; ib < n[b]; ++ib) {
        for (int ic = 0; ic < n[c]; ++ic) {
          auto at = [&](int db, int dc) {
            int idx[3];
            idx[a] = ia;
            idx[b] = ib + db;
            idx[c] = ic + dc;
            return vertex(idx[0], idx[1], idx[2]);
          };
          const int v00 = at(0, 0), v10 = at(1, 0), v11 = at(1, 1), v01 = at(0, 1);
          if (side == 1) {  // outward = +a: counter-clockwise in (b, c)
            mesh.faces.push_back({v00, v10, v11});
            mesh.faces.push_back({v00, v11, v01});
          } else {
            mesh.faces.push_back({v00, v11, v10});
            mesh.faces.push_back({v00, v01, v11});
          }
        }
      }
    }
  }
  return mesh;
}

// Rounded box (sphere when e = 0): the lattice point's nearest point on the inner box, pushed out
// by rho along the direction to the lattice point.
TriangleMesh rounded_box_mesh(const Eigen::Vector3d& e, double rho, int curved, double flat_step) {
  std::array<std::vector<double>, 3> coords;
  for (int a = 0; a < 3; ++a) {
    const int flat = e[a] > 0 ? std::max(1, static_cast<int>(std::ceil(2 * e[a] / flat_step))) : 0;
    coords[a] = axis_coordinates(e[a], rho, curved, flat);
  }
  return cube_lattice_mesh(coords, [&](const Eigen::Vector3d& v) {
    const Eigen::Vector3d inner = v.cwiseMax(-e).cwiseMin(e);
    return Eigen::Vector3d(inner + rho * (v - inner).normalized());
  });
}

TriangleMesh blob_mesh(const ShapeParams& p, int curved) {
  std::array<std::vector<double>, 3> coords;
  for (auto& c : coords) c = axis_coordinates(0.0, 1.0, curved, 0);
  return cube_lattice_mesh(coords, [&](const Eigen::Vector3d& v) {
    const Eigen::Vector3d d = v.normalized();
    return Eigen::Vector3d(p.blob_radius * (1.0 + blob_g(p, d, nullptr)) * d);
  });
}

TriangleMesh torus_mesh(double big_r, double small_r, int nu, int nv) {
  TriangleMesh mesh;
  mesh.vertices.reserve(static_cast<size_t>(nu) * nv);
  for (int i = 0; i < nu; ++i) {
    const double u = 2 * kPi * i / nu;
    for (int j = 0; j < nv; ++j) {
      const double v = 2 * kPi * j / nv;
      const double ring = big_r + small_r * std::cos(v);
      mesh.vertices.emplace_back(ring * std::cos(u), ring * std::sin(u), small_r * std::sin(v));
    }
  }
  auto id = [&](int i, int j) { return (i % nu) * nv + (j % nv); };
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      // dp/du x dp/dv points outward, so (u, v)-counter-clockwise quads face out.
      mesh.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      mesh.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return mesh;
}

// The tessellation at refinement factor `scale` (1 = first estimate from curvature).
TriangleMesh tessellate(Shape shape, const ShapeParams& p, double scale) {
  const double sag = p.max_relative_sag * shape_size(shape, p);
  // A planar triangle with diagonal d on a surface of curvature k deviates by about k d^2 / 8;
  // the quads' diagonals span about 1.9 angular steps (sqrt 2, times the tan-warp stretch).
  auto angular_step = [&](double radius) { return std::sqrt(8 * sag / radius) / 1.9; };
  switch (shape) {
    case Shape::kSphere:
    case Shape::kRoundedBox: {
      const double rho = shape == Shape::kSphere ? p.radius : p.rounding_radius;
      const Eigen::Vector3d e = shape == Shape::kSphere ? Eigen::Vector3d::Zero() : p.half_extents;
      const int curved = std::max(2, static_cast<int>(std::ceil(scale * (kPi / 4) / angular_step(rho))));
      // Flat parts have no sag; keep their triangles within a few times the curved ones' size.
      const double flat_step = std::max(4 * rho * kPi / 4 / curved, shape_size(shape, p) / 40);
      return rounded_box_mesh(e, rho, curved, flat_step);
    }
    case Shape::kBlob: {
      // The harmonics raise the curvature above 1/r0; 5x is a first guess the loop corrects.
      const int curved =
          std::max(2, static_cast<int>(std::ceil(scale * (kPi / 4) / angular_step(p.blob_radius / 5.0))));
      return blob_mesh(p, curved);
    }
    case Shape::kTorus: {
      // Split the sag budget between the tube direction (curvature 1/r) and the ring direction
      // (at most 1/(R - r), over arc steps of at most (R + r) du).
      const double dv = std::sqrt(4 * sag / p.minor_radius);
      const double du =
          std::sqrt(4 * sag * (p.major_radius - p.minor_radius)) / (p.major_radius + p.minor_radius);
      const int nu = std::max(8, static_cast<int>(std::ceil(scale * 2 * kPi / du)));
      const int nv = std::max(8, static_cast<int>(std::ceil(scale * 2 * kPi / dv)));
      return torus_mesh(p.major_radius, p.minor_radius, nu, nv);
    }
  }
  throw std::invalid_argument("unknown shape");
}

std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void require_positive(double v, const char* field) {
  if (!(v > 0) || !std::isfinite(v)) {
    throw std::invalid_argument(std::string("shape parameter ") + field + " must be a positive number (got " +
                                number(v) + ")");
  }
}

}  // namespace

const char* shape_name(Shape shape) {
  switch (shape) {
    case Shape::kSphere:
      return "sphere";
    case Shape::kTorus:
      return "torus";
    case Shape::kRoundedBox:
      return "rounded_box";
    case Shape::kBlob:
      return "blob";
  }
  return "unknown";
}

Shape parse_shape(const std::string& name) {
  for (Shape s : {Shape::kSphere, Shape::kTorus, Shape::kRoundedBox, Shape::kBlob}) {
    if (name == shape_name(s)) return s;
  }
  throw std::invalid_argument("unknown shape '" + name + "' (valid: sphere, torus, rounded_box, blob)");
}

double shape_size(Shape shape, const ShapeParams& p) {
  switch (shape) {
    case Shape::kSphere:
      return p.radius;
    case Shape::kTorus:
      return p.major_radius + p.minor_radius;
    case Shape::kRoundedBox:
      return p.half_extents.maxCoeff() + p.rounding_radius;
    case Shape::kBlob:
      return p.blob_radius;
  }
  return 0;
}

ShapeParams shape_params_for_size(Shape shape, double size) {
  require_positive(size, "size");
  ShapeParams p;
  const double k = size / shape_size(shape, p);
  p.radius *= k;
  p.major_radius *= k;
  p.minor_radius *= k;
  p.half_extents *= k;
  p.rounding_radius *= k;
  p.blob_radius *= k;
  return p;
}

void check_shape_params(Shape shape, const ShapeParams& p) {
  // Below 1e-6 the meshes run to tens of millions of triangles; above 0.1 they are not the shape.
  if (!(p.max_relative_sag >= 1e-6 && p.max_relative_sag < 0.1)) {
    throw std::invalid_argument("shape parameter max_relative_sag must lie in [1e-6, 0.1) (got " +
                                number(p.max_relative_sag) + ")");
  }
  switch (shape) {
    case Shape::kSphere:
      require_positive(p.radius, "radius");
      break;
    case Shape::kTorus:
      require_positive(p.major_radius, "major_radius");
      require_positive(p.minor_radius, "minor_radius");
      if (p.minor_radius >= p.major_radius) {
        throw std::invalid_argument("shape parameter minor_radius (" + number(p.minor_radius) +
                                    ") must be smaller than major_radius (" + number(p.major_radius) + ")");
      }
      break;
    case Shape::kRoundedBox:
      for (int a = 0; a < 3; ++a) {
        if (!(p.half_extents[a] >= 0) || !std::isfinite(p.half_extents[a])) {
          throw std::invalid_argument("shape parameter half_extents[" + std::to_string(a) +
                                      "] must be >= 0 (got " + number(p.half_extents[a]) + ")");
        }
      }
      require_positive(p.rounding_radius, "rounding_radius");
      break;
    case Shape::kBlob: {
      require_positive(p.blob_radius, "blob_radius");
      double bound = 0;
      for (int k = 0; k < kBlobTerms; ++k) bound += std::abs(p.blob_coefficients[k]) * kBlobBasisMax[k];
      if (!(bound <= 0.9)) {
        throw std::invalid_argument("shape parameter blob_coefficients: sum |c_k| max|P_k| = " +
                                    number(bound) + " must be <= 0.9 so the radius stays positive");
      }
      break;
    }
  }
}

TriangleMesh make_shape(Shape shape, const ShapeParams& params) {
  check_shape_params(shape, params);
  const double target = params.max_relative_sag * shape_size(shape, params);
  double scale = 1.0;
  // Sag falls with the square of the resolution: refine by the measured ratio until it holds.
  for (int attempt = 0; attempt < 8; ++attempt) {
    TriangleMesh mesh = tessellate(shape, params, scale);
    const double sag = measure_sag(mesh, shape, params);
    if (sag <= target) return mesh;
    scale *= std::sqrt(sag / target) * 1.05;
  }
  throw std::invalid_argument(std::string("cannot tessellate the ") + shape_name(shape) +
                              " within max_relative_sag " + number(params.max_relative_sag));
}

double shape_signed_distance(Shape shape, const ShapeParams& p, const Eigen::Vector3d& x) {
  switch (shape) {
    case Shape::kSphere:
      return x.norm() - p.radius;
    case Shape::kTorus: {
      const double ring = std::hypot(x.x(), x.y()) - p.major_radius;
      return std::hypot(ring, x.z()) - p.minor_radius;
    }
    case Shape::kRoundedBox: {
      const Eigen::Vector3d q = x.cwiseAbs() - p.half_extents;
      const double outside = q.cwiseMax(0.0).norm();
      const double inside = std::min(q.maxCoeff(), 0.0);
      return outside + inside - p.rounding_radius;
    }
    case Shape::kBlob: {
      if (x.norm() == 0) return -p.blob_radius * (1.0 + blob_g(p, Eigen::Vector3d::UnitZ(), nullptr));
      Eigen::Vector3d grad;
      const double f = blob_implicit(p, x, &grad);
      return f / grad.norm();
    }
  }
  return 0;
}

double shape_distance(Shape shape, const ShapeParams& params, const Eigen::Vector3d& point) {
  return std::abs(shape_signed_distance(shape, params, point));
}

Eigen::Vector3d shape_true_normal(Shape shape, const ShapeParams& p, const Eigen::Vector3d& x) {
  switch (shape) {
    case Shape::kSphere:
      return x.norm() > 0 ? Eigen::Vector3d(x.normalized()) : Eigen::Vector3d::Zero();
    case Shape::kTorus: {
      const double rxy = std::hypot(x.x(), x.y());
      if (rxy == 0) return Eigen::Vector3d::Zero();
      const Eigen::Vector3d centre(p.major_radius * x.x() / rxy, p.major_radius * x.y() / rxy, 0.0);
      const Eigen::Vector3d off = x - centre;
      return off.norm() > 0 ? Eigen::Vector3d(off.normalized()) : Eigen::Vector3d::Zero();
    }
    case Shape::kRoundedBox: {
      const Eigen::Vector3d inner = x.cwiseMax(-p.half_extents).cwiseMin(p.half_extents);
      const Eigen::Vector3d off = x - inner;
      if (off.norm() > 0) return off.normalized();
      // Inside the inner box the nearest surface point lies across the nearest face.
      const Eigen::Vector3d q = x.cwiseAbs() - p.half_extents;
      int axis = 0;
      q.maxCoeff(&axis);
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = x[axis] < 0 ? -1.0 : 1.0;
      return n;
    }
    case Shape::kBlob: {
      if (x.norm() == 0) return Eigen::Vector3d::Zero();
      const Eigen::Vector3d d = x.normalized();
      const Eigen::Vector3d on_surface = p.blob_radius * (1.0 + blob_g(p, d, nullptr)) * d;
      Eigen::Vector3d grad;
      blob_implicit(p, on_surface, &grad);
      return grad.normalized();
    }
  }
  return Eigen::Vector3d::Zero();
}

double measure_sag(const TriangleMesh& mesh, Shape shape, const ShapeParams& params) {
  static const double kBary[][3] = {{1, 0, 0},
                                    {0, 1, 0},
                                    {0, 0, 1},
                                    {0.5, 0.5, 0},
                                    {0, 0.5, 0.5},
                                    {0.5, 0, 0.5},
                                    {1. / 3, 1. / 3, 1. / 3},
                                    {2. / 3, 1. / 6, 1. / 6},
                                    {1. / 6, 2. / 3, 1. / 6},
                                    {1. / 6, 1. / 6, 2. / 3}};
  const int64_t count = static_cast<int64_t>(mesh.faces.size());
  std::vector<double> worst(mesh.faces.size(), 0.0);
#pragma omp parallel for schedule(static)
  for (int64_t f = 0; f < count; ++f) {
    const auto& t = mesh.faces[f];
    double w = 0;
    for (const auto& b : kBary) {
      const Eigen::Vector3d x =
          b[0] * mesh.vertices[t[0]] + b[1] * mesh.vertices[t[1]] + b[2] * mesh.vertices[t[2]];
      w = std::max(w, shape_distance(shape, params, x));
    }
    worst[f] = w;
  }
  return worst.empty() ? 0.0 : *std::max_element(worst.begin(), worst.end());
}

void mesh_bounds(const TriangleMesh& mesh, Eigen::Vector3d* min, Eigen::Vector3d* max) {
  if (mesh.vertices.empty()) throw std::invalid_argument("mesh has no vertices");
  *min = mesh.vertices.front();
  *max = mesh.vertices.front();
  for (const auto& v : mesh.vertices) {
    *min = min->cwiseMin(v);
    *max = max->cwiseMax(v);
  }
}

void rescale_mesh(TriangleMesh* mesh, double size) {
  Eigen::Vector3d lo, hi;
  mesh_bounds(*mesh, &lo, &hi);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double half = 0.5 * (hi - lo).maxCoeff();
  if (!(half > 0)) throw std::invalid_argument("the mesh has zero extent; cannot rescale it");
  for (auto& v : mesh->vertices) v = centre + (v - centre) * (size / half);
}

std::vector<RadialBump> random_bumps(int count, double max_height, double min_width, double max_width,
                                     uint64_t seed) {
  if (count < 0 || !(max_height > 0) || !(min_width > 0) || !(max_width >= min_width))
    throw std::invalid_argument("random_bumps: need count >= 0, max_height > 0, 0 < min_width <= max_width");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<RadialBump> bumps(static_cast<size_t>(count));
  for (RadialBump& b : bumps) {
    Eigen::Vector3d d;
    do d = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    while (d.norm() < 1e-9);
    b.direction = d.normalized();
    const double magnitude = max_height * (0.5 + 0.5 * unit(rng));
    b.height = unit(rng) < 0.5 ? -magnitude : magnitude;
    b.width = min_width + (max_width - min_width) * unit(rng);
  }
  return bumps;
}

void add_radial_bumps(TriangleMesh* mesh, const std::vector<RadialBump>& bumps) {
  for (Eigen::Vector3d& v : mesh->vertices) {
    const double r = v.norm();
    if (r == 0) continue;
    const Eigen::Vector3d d = v / r;
    double scale = 1.0;
    for (const RadialBump& b : bumps) scale += b.height * std::exp(-(1.0 - d.dot(b.direction)) / (b.width * b.width));
    if (!(scale > 0)) throw std::invalid_argument("add_radial_bumps: the dents reach through the origin");
    v *= scale;
  }
  mesh->normals.clear();
}

}  // namespace s2m
