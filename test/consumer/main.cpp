// Builds the Table II path and one guidance step through the installed headers and library.
#include <pbn/control/nlgl.hpp>
#include <pbn/geometry/reference_path.hpp>
#include <pbn/paper.hpp>

#include <cmath>
#include <cstdio>

int main() {
  const pbn::ReferencePath path = pbn::paper::table2_path();
  pbn::Nlgl nlgl;
  nlgl.configure({5e-3, 5e-3}, &path);
  const pbn::GuidanceResult g = nlgl.step(pbn::paper::start_pose());
  std::printf("path %.1f mm, first c^d (%.3f, %.3f) 1/m\n", path.length_m() * 1e3, g.cd.x(), g.cd.y());
  return g.valid && std::abs(path.length_m() - 0.12) < 1e-12 ? 0 : 1;
}
