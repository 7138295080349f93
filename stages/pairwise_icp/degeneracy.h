// Degeneracy of a refined pair: how well the fit constrains each rotation and translation, from
// the point-to-plane information against the point-to-point one (docs/stages/pairwise_icp.md).
#pragma once

#include <Eigen/Core>

#include "pipeline/core/pairs.h"

namespace s2m::icp {

// Both matrices in IcpResult's 6-vector (rotation xyz about the target origin in radians,
// translation xyz in scan units), over the same N matched points q with target normals n:
// `plane_information` = sum J J^T, J = (q x n, n); `point_information` = Open3D's sum G^T G,
// G = [-[q]x | I]. About the matched points' centroid c, a motion m moves the points by a total
// m^T P m (P = point_information there) of which the fit sees m^T A m along the normals
// (A = plane_information there). Per block, with the other block free (Schur complement of A),
// the ratio of the two is the share of that motion the fit sees: 1 = all of it (a translation
// along the normal of a plane), 0 = none (a slide along the plane). Directions whose share is
// below `degeneracy_ratio` are weak; the pair is degenerate when any is. Not assessed (assessed
// false) with fewer than 3 matched points or a zero plane_information.
PairConstraint analyse_constraint(const Matrix6d& plane_information, const Matrix6d& point_information,
                                  double degeneracy_ratio);

// "translation along [0.99 0.01 0]" or "rotation about [0 0 1]": one weak direction for summaries.
std::string describe(const WeakDirection& weak);

}  // namespace s2m::icp
