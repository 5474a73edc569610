#include "pbn/bench/command_guard.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "pbn/needle/permissibility.hpp"
#include "pbn/units.hpp"

namespace pbn {

using units::m_to_mm;

void CommandGuard::configure(const PbnModel& model, const CommandGuardConfig& cfg) {
  if (!(cfg.o_max_m > 0.0) || !(cfg.max_speed_mps > 0.0) || !(cfg.offset_tolerance_m >= 0.0))
    throw std::invalid_argument("command guard: o_max, the speed limit and the offset tolerance must be positive");
  model_ = &model;
  cfg_ = cfg;
  reset(Offsets::Zero(), 0.0);
}

void CommandGuard::reset(const Offsets& p_m, double t_s) noexcept {
  last_sent_ = p_m;
  last_sent_t_s_ = t_s;
  why_.clear();
}

bool CommandGuard::check(double t, const Offsets& p, const Offsets& v, const Offsets& l, const std::array<double, kSegments>& home_m,
                         bool in_tissue) noexcept {
  why_.clear();
  if (!p.allFinite() || !v.allFinite()) {
    why_.set("command guard: non-finite setpoint; nothing was sent");
  } else if (const double o = relative_offsets(p).maxCoeff(); in_tissue && o > cfg_.o_max_m + cfg_.offset_tolerance_m) {
    why_.set("command guard: offset beyond o_max: max offset %.4f mm > o_max %.4f mm; nothing was sent", m_to_mm(o), m_to_mm(cfg_.o_max_m));
  } else if (const double step = (p - last_sent_).cwiseAbs().maxCoeff(), elapsed = std::max(t - last_sent_t_s_, 0.0);
             step > cfg_.max_speed_mps * elapsed + 1e-9) {
    why_.set("command guard: speed limit: a setpoint step of %.4f mm in %.2f ms (limit %.3f mm/s); nothing was sent", m_to_mm(step),
             units::s_to_ms(elapsed), m_to_mm(cfg_.max_speed_mps));
  } else if (const PermissibilityCheck chk =
                 in_tissue ? check_permissibility(*model_, p, v, 2.0 * kPermissibilityTolerance_m) : PermissibilityCheck{};
             !chk.ok()) {
    why_.set("command guard: permissibility: %s (segment %d); nothing was sent", to_string(chk.verdict), chk.segment + 1);
  } else {
    for (int i = 0; i < kSegments; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const double abs_pos = l(i) + home_m[k];
      if (abs_pos < cfg_.min_position_m[k] || abs_pos > cfg_.max_position_m[k]) {
        why_.set("command guard: software limit: segment %d setpoint %.3f mm outside [%.3f, %.3f] mm; nothing was sent", i + 1,
                 m_to_mm(abs_pos), m_to_mm(cfg_.min_position_m[k]), m_to_mm(cfg_.max_position_m[k]));
        break;
      }
    }
  }
  if (why_.empty()) return true;
  ++rejections_;
  return false;
}

}  // namespace pbn
