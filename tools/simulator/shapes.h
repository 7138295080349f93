// Analytic test objects for the virtual range scanner: exact surfaces (sphere, torus, rounded box,
// an asymmetric blob) with their distance and normal functions, tessellated to a known sag bound.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/core/mesh.h"  // TriangleMesh: faces counter-clockwise seen from outside

namespace s2m {

// Every analytic shape is centred at the origin of its own (object = world) frame.
enum class Shape {
  kSphere,      // radius
  kTorus,       // major_radius R around the z axis, tube minor_radius r
  kRoundedBox,  // offset surface at rounding_radius of the box [-half_extents, +half_extents]
  kBlob,        // star-shaped r(d) = blob_radius * (1 + sum_k blob_coefficients[k] * P_k(d))
};

// Number of real harmonic polynomials of degree 1..3 the blob is built from (3 + 5 + 7).
inline constexpr int kBlobTerms = 15;

// Dimensions of the shapes, in scan units. Only the fields of the chosen shape are used.
struct ShapeParams {
  double radius = 1.0;        // sphere radius
  double major_radius = 0.7;  // torus: distance from the z axis to the tube's centre circle
  double minor_radius = 0.3;  // torus: tube radius (< major_radius)
  Eigen::Vector3d half_extents{0.8, 0.55, 0.35};  // rounded box: the inner (sharp) box
  double rounding_radius = 0.2;                   // rounded box: offset distance (> 0)
  double blob_radius = 1.0;                       // blob: r0, the mean radius
  // Blob: weights of the harmonic polynomials P_k (see blob_basis in shapes.cpp for the order:
  // x y z | xy yz zx x²-y² 3z²-1 | x(x²-3y²) y(3x²-y²) xyz z(5z²-3) x(5z²-1) y(5z²-1) z(x²-y²)).
  // The default mixes degrees 2 and 3 so that no rotation other than the identity maps the
  // blob onto itself.
  std::array<double, kBlobTerms> blob_coefficients{0.0,  0.0,   0.0,  0.10, -0.07, 0.08, 0.07, 0.05,
                                                   0.05, -0.04, 0.30, 0.03, -0.04, 0.05, 0.10};
  // Tessellation: largest allowed distance between the triangles and the analytic surface,
  // as a fraction of shape_size(), in [1e-6, 0.1).
  double max_relative_sag = 1e-4;
};

// "sphere", "torus", "rounded_box", "blob"; parse_shape throws std::invalid_argument otherwise.
const char* shape_name(Shape shape);
Shape parse_shape(const std::string& name);

// The shape's characteristic size: half its largest bounding-box extent for sphere (r), torus
// (R + r) and rounded box (max half extent + rounding); the mean radius r0 for the blob.
double shape_size(Shape shape, const ShapeParams& params);

// The default proportions, scaled so that shape_size(shape, result) == size (size > 0;
// std::invalid_argument otherwise). All length fields are scaled by the same factor.
ShapeParams shape_params_for_size(Shape shape, double size);

// Throws std::invalid_argument naming the offending field when the parameters do not describe a
// valid surface (non-positive lengths, r >= R, a blob whose radius could reach zero, sag <= 0).
void check_shape_params(Shape shape, const ShapeParams& params);

// Watertight, outward-oriented tessellation whose triangles lie within
// max_relative_sag * shape_size() of the surface (all vertices lie on it exactly, up to rounding).
TriangleMesh make_shape(Shape shape, const ShapeParams& params);

// Signed distance to the analytic surface, positive outside. Exact for sphere, torus and rounded
// box. For the blob it is the first-order estimate F/|grad F| of F(p) = |p| - r(p/|p|): its error
// grows like (distance)^2 * curvature, so it is accurate near the surface (where tests use it).
double shape_signed_distance(Shape shape, const ShapeParams& params, const Eigen::Vector3d& point);

// Unsigned distance: |shape_signed_distance|.
double shape_distance(Shape shape, const ShapeParams& params, const Eigen::Vector3d& point);

// Outward unit normal of the analytic surface at the surface point nearest to `point` (sphere,
// torus, rounded box: exact), or, for the blob, at the radial projection of `point` onto it.
// Undefined (returns the zero vector) only at points with no unique nearest direction, such as
// the centre of a sphere.
Eigen::Vector3d shape_true_normal(Shape shape, const ShapeParams& params, const Eigen::Vector3d& point);

// Largest distance from `mesh` to the analytic surface found by sampling every triangle at its
// vertices, edge midpoints, centroid and the midpoints between centroid and vertices. For the
// smooth convex-ish patches used here the worst point of a triangle is among these samples
// (for a sphere it is the circumcentre, the hypotenuse midpoint of the near-right triangles).
double measure_sag(const TriangleMesh& mesh, Shape shape, const ShapeParams& params);

// Axis-aligned bounding box of the vertices (min, max); throws std::invalid_argument when empty.
void mesh_bounds(const TriangleMesh& mesh, Eigen::Vector3d* min, Eigen::Vector3d* max);

// Scales the mesh about its bounding-box centre so that half its largest extent is `size` (the
// simulator's --size for a mesh). Throws std::invalid_argument for a mesh of zero extent.
void rescale_mesh(TriangleMesh* mesh, double size);

// A Gaussian bump on a star-shaped surface around the origin: the vertex in direction d (unit)
// moves from radius r to r * (1 + height * exp(-(1 - d.direction) / width^2)). `width` is about
// the bump's angular radius in radians for small widths.
struct RadialBump {
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit
  double height = 0.1;                                   // relative; negative makes a dent
  double width = 0.2;
};

// `count` bumps in directions uniform on the sphere, heights uniform in +-[max_height / 2,
// max_height] (both signs), widths uniform in [min_width, max_width]; the same for a given seed.
std::vector<RadialBump> random_bumps(int count, double max_height, double min_width, double max_width,
                                     uint64_t seed);

// Moves every vertex radially by the bumps (about the origin) and drops the vertex normals, which
// no longer hold. For a star-shaped mesh such as the blob's, the result stays star-shaped when
// the sum of |height| stays below 1. The faces need to be fine against the widths (a blob at the
// default sag bound has edges about 0.01 of its radius).
void add_radial_bumps(TriangleMesh* mesh, const std::vector<RadialBump>& bumps);

}  // namespace s2m
