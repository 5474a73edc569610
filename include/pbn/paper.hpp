#pragma once
// The paper's reference set-up in one place: the Table II path and the Table IV parameters.
// Everything here is SI; the comments give the paper's units.

#include <vector>

#include "pbn/control/controller.hpp"
#include "pbn/geometry/reference_path.hpp"

namespace pbn::paper {

/// Table II: 10 mm straight; 55 mm at 6.67 1/m in the plane at 15 deg; 55 mm at 5 1/m at 105 deg.
std::vector<PathSection> table2_sections();
/// The Table II path from the origin with T = +z, N1 = +x, N2 = +y, sampled at 50 um.
ReferencePath table2_path(double sample_m = ReferencePath::kDefaultSampleM);
/// The world start pose of the paper's simulations: p = 0, T = +z, N1 = +x, N2 = +y.
Eigen::Matrix4d start_pose();

/// Table IV, NLGL-LADRC: r 5 mm, kp 2.48, Q = I, h 0.076 s, o_max 30 mm, w0 1.32, m 5 mm, and
/// Table V's nu_s 5.5 mm/s, nu_all 1 mm/s. eta is not in the paper: 3 (1/m)/mm (../shared/docs/paper-notes.md).
ControllerConfig table4_ladrc();
/// Table IV, NLGL-NADRC: r 4 mm, kp 3.4, h 0.11 s, alpha1 0.7, alpha2 0.45, delta 0.56, beta1 1.74.
ControllerConfig table4_nadrc();

}  // namespace pbn::paper
