// The simulated object several tests register: a blob with 120 radial bumps (structure for
// features and ICP to hold on to) seen by a turntable ring of eight views and one from above.
#pragma once

#include "pipeline/core/mesh.h"
#include "tools/simulator/shapes.h"
#include "tools/simulator/simulator.h"

namespace s2m::test {

inline TriangleMesh bumpy_blob() {
  TriangleMesh mesh = make_shape(Shape::kBlob, shape_params_for_size(Shape::kBlob, 1.0));
  add_radial_bumps(&mesh, random_bumps(120, 0.06, 0.05, 0.12, 3));
  return mesh;
}

// Eight views at 25 degrees elevation and one from above, 120 x 160 range images.
inline ScannerRig nine_view_rig(double noise_sigma) {
  ScannerRig rig;
  rig.ring_views = 8;
  rig.elevation_deg = 25;
  rig.top_view = true;
  rig.rows = 120;
  rig.cols = 160;
  rig.noise_sigma = noise_sigma;
  rig.seed = 5;
  return rig;
}

}  // namespace s2m::test
