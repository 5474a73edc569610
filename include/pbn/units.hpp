#pragma once
// The one place where pbn converts between the units users and the paper speak (mm, deg, pm,
// mm/s) and the SI units inside the math (m, rad, m/s). Every edge (scenario files, CSV,
// command-line output, telemetry in mm) converts through these and nowhere else.

namespace pbn::units {

constexpr double kPi = 3.14159265358979323846;

constexpr double mm_to_m(double v_mm) { return v_mm * 1e-3; }
constexpr double m_to_mm(double v_m) { return v_m * 1e3; }
constexpr double um_to_m(double v_um) { return v_um * 1e-6; }
constexpr double m_to_um(double v_m) { return v_m * 1e6; }
constexpr double deg_to_rad(double v_deg) { return v_deg * (kPi / 180.0); }
constexpr double rad_to_deg(double v_rad) { return v_rad * (180.0 / kPi); }
constexpr double nm_to_m(double v_nm) { return v_nm * 1e-9; }
constexpr double pm_to_nm(double v_pm) { return v_pm * 1e-3; }
constexpr double ms_to_s(double v_ms) { return v_ms * 1e-3; }
constexpr double s_to_ms(double v_s) { return v_s * 1e3; }
constexpr double ns_to_s(double v_ns) { return v_ns * 1e-9; }
constexpr double ns_to_us(double v_ns) { return v_ns * 1e-3; }
constexpr double ns_to_ms(double v_ns) { return v_ns * 1e-6; }
/// eta of eq. (3): the paper's [1/m per mm of offset] to SI [1/m per m] = [1/m^2].
constexpr double per_m_per_mm_to_per_m2(double v) { return v * 1e3; }
constexpr double per_m2_to_per_m_per_mm(double v) { return v * 1e-3; }

}  // namespace pbn::units
