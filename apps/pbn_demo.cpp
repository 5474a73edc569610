// pbn-demo: the controller core in closed loop with an ideal kinematic needle (eq. 3 with no
// disturbance) on the Table II path from the paper's 1.5 mm / 1.5 mm start, LADRC and NADRC
// with the Table IV parameters. Prints the Table III metrics.
#include <cstdio>
#include <cstring>
#include <exception>

#include "pbn/paper.hpp"
#include "pbn/sim/kinematic_loop.hpp"
#include "pbn/units.hpp"

int main(int argc, char** argv) {
  using namespace pbn;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "-h") == 0 || std::strcmp(argv[i], "--help") == 0) {
      std::printf(
          "usage: pbn-demo\n  Runs NLGL-LADRC and NLGL-NADRC (Table IV) on the Table II path with an ideal\n"
          "  kinematic needle and prints the tracking error (Table III metrics).\n");
      return 0;
    }
    std::fprintf(stderr, "pbn-demo: unknown argument '%s' (try --help)\n", argv[i]);
    return 2;
  }
  try {
    const ReferencePath path = paper::table2_path();
    const Eigen::Vector3d& end = path.end();
    std::printf("Table II path: %.1f mm, ends at (%.2f, %.2f, %.2f) mm, kappa_max %.2f 1/m\n", units::m_to_mm(path.length_m()),
                units::m_to_mm(end.x()), units::m_to_mm(end.y()), units::m_to_mm(end.z()), path.kappa_max_per_m());
    std::printf("ideal kinematic needle (eq. 3, no disturbance), start offset (1.5, 1.5, 0) mm, metrics from 20 mm\n\n");
    std::printf("%-12s %8s %8s %8s %9s %8s %7s %9s %6s\n", "controller", "mean_mm", "std_mm", "max_mm", "target_mm", "settle", "cycles",
                "time_s", "viol");
    struct Row {
      const char* name;
      ControllerConfig cfg;
    };
    const Row rows[] = {{"NLGL-LADRC", paper::table4_ladrc()}, {"NLGL-NADRC", paper::table4_nadrc()}};
    int failures = 0;
    for (const Row& row : rows) {
      KinematicLoopConfig cfg;
      cfg.controller = row.cfg;
      cfg.start_offset_m = Eigen::Vector3d(1.5e-3, 1.5e-3, 0.0);
      const KinematicLoopResult r = run_kinematic_loop(path, cfg);
      const TrackingMetrics& m = r.metrics;
      std::printf("%-12s %8.3f %8.3f %8.3f %9.3f %8.1f %7d %9.1f %6d\n", row.name, units::m_to_mm(m.mean_m), units::m_to_mm(m.std_m),
                  units::m_to_mm(m.max_m), units::m_to_mm(m.target_m), units::m_to_mm(m.settle_depth_m), r.cycles, r.duration_s,
                  r.permissibility_violations);
      failures += r.permissibility_violations;
    }
    std::printf("\nTable III (paper, with FBG noise): LADRC 0.17 / 0.11 / 0.42 / 0.16 mm, NADRC 0.26 / 0.13 / 0.54 / 0.32 mm\n");
    return failures == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-demo: %s\n", e.what());
    return 1;
  }
}
