#include "pbn/paper.hpp"

#include "pbn/geometry/ptf.hpp"
#include "pbn/units.hpp"

namespace pbn::paper {

using units::deg_to_rad;
using units::mm_to_m;

std::vector<PathSection> table2_sections() {
  return {{mm_to_m(10.0), 0.0, deg_to_rad(0.0)}, {mm_to_m(55.0), 6.67, deg_to_rad(15.0)}, {mm_to_m(55.0), 5.0, deg_to_rad(105.0)}};
}

Eigen::Matrix4d start_pose() { return ptf::make_pose(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX()); }

ReferencePath table2_path(double sample_m) { return ReferencePath::from_sections(table2_sections(), start_pose(), sample_m); }

ControllerConfig table4_ladrc() {
  ControllerConfig c;
  c.guidance.sphere_radius_m = mm_to_m(5.0);
  c.guidance.step_m = mm_to_m(5.0);
  c.adrc.kind = EsoKind::kLinear;
  c.adrc.kp = 2.48;
  c.adrc.h_s = 0.076;
  c.adrc.omega_o = 1.32;
  c.needle.eta_per_m2 = units::per_m_per_mm_to_per_m2(3.0);
  c.needle.o_max_m = mm_to_m(30.0);
  c.programming.nu_s_mps = mm_to_m(5.5);
  c.programming.nu_all_mps = mm_to_m(1.0);
  return c;
}

ControllerConfig table4_nadrc() {
  ControllerConfig c = table4_ladrc();
  c.guidance.sphere_radius_m = mm_to_m(4.0);
  c.adrc.kind = EsoKind::kNonlinear;
  c.adrc.kp = 3.4;
  c.adrc.h_s = 0.11;
  c.adrc.alpha1 = 0.7;
  c.adrc.alpha2 = 0.45;
  c.adrc.delta_per_m = 0.56;
  c.adrc.beta1_n = 1.74;
  return c;
}

}  // namespace pbn::paper
