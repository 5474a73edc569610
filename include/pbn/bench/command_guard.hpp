#pragma once
// The last check before a setpoint goes to the drives: finite values, offsets within o_max,
// speed since the last setpoint sent, the permissibility conditions P1-P3 and the drives'
// software limits. A refused setpoint is not sent; the reason is recorded without formatting
// (real-time path: no allocation, no exception, no text).

#include <array>

#include "pbn/canopen/drive.hpp"
#include "pbn/needle/pbn_model.hpp"
#include "pbn/rt/deferred_text.hpp"

namespace pbn {

struct CommandGuardConfig {
  double o_max_m = 0.0;                                              ///< the needle's largest offset [m]
  double offset_tolerance_m = 0.0;                                   ///< allowed beyond o_max [m]
  double max_speed_mps = 0.0;                                        ///< max(nu_s, nu_all) x the speed margin [m/s]
  std::array<double, kSegments> min_position_m{}, max_position_m{};  ///< drive software limits (absolute) [m]
};

class CommandGuard {
 public:
  /// model must outlive the guard.
  void configure(const PbnModel& model, const CommandGuardConfig& cfg);
  /// The setpoints start from distal positions p_m at time t_s (nothing sent yet).
  void reset(const Offsets& p_m, double t_s) noexcept;
  /// Distal positions p [m] with velocities v [m/s], insertion lengths l [m] from home, home
  /// the drives' absolute positions at insertion 0 [m]. false: refused; why() says what.
  /// in_tissue = false (a retract's last phase, every tip behind the entry): P1-P2 not checked.
  [[nodiscard]] bool check(double t_s, const Offsets& p, const Offsets& v, const Offsets& l, const std::array<double, kSegments>& home_m,
                           bool in_tissue = true) noexcept;
  /// The setpoint p was sent at t.
  void sent(const Offsets& p, double t_s) noexcept {
    last_sent_ = p;
    last_sent_t_s_ = t_s;
  }
  const rt::DeferredText& why() const { return why_; }
  int rejections() const { return rejections_; }

 private:
  const PbnModel* model_ = nullptr;
  CommandGuardConfig cfg_;
  Offsets last_sent_ = Offsets::Zero();
  double last_sent_t_s_ = 0.0;
  rt::DeferredText why_;
  int rejections_ = 0;
};

}  // namespace pbn
