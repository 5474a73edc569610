#include "pbn/control/tip_programming.hpp"
#include "pbn/units.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace pbn {
namespace {
constexpr double kTol = kPermissibilityTolerance_m;
constexpr double kMinMove_m = 1e-12;  // moves shorter than this are not commanded
// Segments this close count as level when the leader L is chosen. The leader is the one segment
// the plan holds still, so a segment chosen within this of the true lead lets the lead drop by
// the difference in every tick; with kTol (1 um) such drops added up over one cycle's ticks to
// more than 1 um (target-hitting, seed 9: 1.13 um, P3). At 1 nm they stay far below it.
constexpr double kLevel_m = 1e-9;
}  // namespace

const char* to_string(PlanStatus s) noexcept {
  switch (s) {
    case PlanStatus::kOk: return "ok";
    case PlanStatus::kInvalidInput: return "invalid input";
    case PlanStatus::kNotPermissible: return "not permissible";
  }
  return "unknown";
}

void TipProgrammer::configure(const PbnModel& model, const ProgrammingConfig& c) {
  if (!(c.nu_s_mps > 0.0) || !std::isfinite(c.nu_s_mps))
    throw std::invalid_argument("controller.nu_s_mm_s must be > 0 (got " + std::to_string(units::m_to_mm(c.nu_s_mps)) + ")");
  if (!(c.nu_all_mps > 0.0) || !std::isfinite(c.nu_all_mps))
    throw std::invalid_argument("controller.nu_all_mm_s must be > 0 (got " + std::to_string(units::m_to_mm(c.nu_all_mps)) + ")");
  if (c.samples_per_phase < 2 || c.samples_per_phase > 1000)
    throw std::invalid_argument("controller.samples_per_phase must be in [2, 1000]");
  model_ = &model;
  config_ = c;
}

void TipProgrammer::add_phase(TipProgram& p, Offsets& pos, int line, std::initializer_list<std::pair<int, double>> moves) const noexcept {
  ProgramPhase ph;
  ph.line = line;
  ph.start_m = pos;
  for (const auto& [seg, to] : moves) {
    if (std::abs(to - pos(seg)) <= kMinMove_m) continue;
    ph.moves[static_cast<std::size_t>(ph.count++)] = {seg, pos(seg), to};
    ph.duration_s = std::max(ph.duration_s, std::abs(to - pos(seg)) / config_.nu_s_mps);
    pos(seg) = to;
  }
  if (ph.count > 0 && p.phase_count < kMaxProgramPhases) p.phases[static_cast<std::size_t>(p.phase_count++)] = ph;
}

TipProgram TipProgrammer::plan(const Offsets& s, const Offsets& od, double advance_m) const noexcept {
  TipProgram p;
  p.start_m = s;
  p.end_m = s;
  p.advance_m = advance_m;
  const double om = model_->config().o_max_m;
  if (!s.allFinite() || !od.allFinite() || !std::isfinite(advance_m) || advance_m < 0.0 || od.minCoeff() < -kTol ||
      od.maxCoeff() > om + kTol || s.maxCoeff() - s.minCoeff() > om + kTol)
    return p;
  p.advance_s = advance_m / config_.nu_all_mps;

  // Desired distal positions keep the leading tip where it is.
  const double lead = s.maxCoeff();
  const double od_max = od.maxCoeff();
  Offsets sd;
  for (int i = 0; i < kSegments; ++i) sd(i) = lead - (od_max - od(i));

  // L: the current leader; L^d: the desired leader. Ties (level segments) resolve toward L = L^d.
  int L = -1, Ld = -1;
  for (int i = 0; i < kSegments && L < 0; ++i)
    if (s(i) >= lead - kLevel_m && od(i) >= od_max - kTol) L = Ld = i;
  if (L < 0) {
    for (int i = 0; i < kSegments && L < 0; ++i)
      if (s(i) >= lead - kLevel_m) L = i;
    for (int i = 0; i < kSegments && Ld < 0; ++i)
      if (od(i) >= od_max - kTol) Ld = i;
  }
  const int D = model_->diagonal(L), Dd = model_->diagonal(Ld);
  int S1 = -1, S2 = -1;  // Algorithm 2, line 1: the segments other than L and D
  for (int i = 0; i < kSegments; ++i)
    if (i != L && i != D) (S1 < 0 ? S1 : S2) = i;
  p.leading = L;
  p.desired_leading = Ld;

  Offsets pos = s;
  // "Position S1 and S2 ... the one to be back moves after the other one finishes".
  auto position_s1_s2 = [&](int line) {
    const int first = sd(S1) >= sd(S2) ? S1 : S2, second = first == S1 ? S2 : S1;
    add_phase(p, pos, line, {{first, sd(first)}});
    add_phase(p, pos, line, {{second, sd(second)}});
  };
  if (Ld == L) {  // lines 2-9
    p.branch = 1;
    if (sd(D) < pos(D) - kTol) {
      add_phase(p, pos, 4, {{D, sd(D)}});  // line 4: retract D
      position_s1_s2(5);                   // line 5
    } else {
      position_s1_s2(7);                   // line 7
      add_phase(p, pos, 8, {{D, sd(D)}});  // line 8: drive D
    }
  } else if (Ld == D) {  // lines 10-17
    p.branch = 2;
    const int Sa = pos(S1) >= pos(S2) ? S1 : S2;  // line 11: the further extended
    const int Sb = Sa == S1 ? S2 : S1;            // line 12: the hind one
    add_phase(p, pos, 13, {{Sa, lead}});          // line 13: S_a forward to the tip of L
    add_phase(p, pos, 14, {{Ld, lead}});          // line 14: L^d forward to the tip of S_a
    add_phase(p, pos, 15, {{L, sd(L)}});          // line 15: retract L
    add_phase(p, pos, 16, {{Sb, sd(Sb)}});        // line 16: position S_b
    add_phase(p, pos, 17, {{Sa, sd(Sa)}});        // line 17: retract S_a
  } else {                                        // lines 18-22
    p.branch = 3;
    add_phase(p, pos, 19, {{Ld, sd(Ld)}});  // line 19: drive L^d
    add_phase(p, pos, 20, {{D, sd(D)}});    // line 20: position D
    add_phase(p, pos, 21, {{Dd, sd(Dd)}});  // line 21: position D^d
    add_phase(p, pos, 22, {{L, sd(L)}});    // line 22: retract L
  }
  p.end_m = pos;

  // Verify every phase by sampling (P1-P3), then optionally overlap what stays permissible.
  double t0 = 0.0;
  for (int k = 0; k < p.phase_count; ++k) {
    double t_bad = 0.0;
    const PermissibilityCheck chk = verify_phase(p.phases[static_cast<std::size_t>(k)], lead, t_bad);
    if (!chk.ok() && p.violation.ok()) {
      p.violation = chk;
      p.violation_time_s = t0 + t_bad;
    }
    t0 += p.phases[static_cast<std::size_t>(k)].duration_s;
  }
  if (!p.violation.ok()) {
    p.status = PlanStatus::kNotPermissible;
    return p;
  }
  if (config_.overlap_phases) merge_phases(p);
  p.programming_s = 0.0;
  for (int k = 0; k < p.phase_count; ++k) p.programming_s += p.phases[static_cast<std::size_t>(k)].duration_s;
  p.status = PlanStatus::kOk;
  return p;
}

void TipProgrammer::phase_state(const ProgramPhase& ph, double t, Offsets& pos, Offsets& vel) const noexcept {
  pos = ph.start_m;
  vel.setZero();
  for (int j = 0; j < ph.count; ++j) {
    const SegmentMove& mv = ph.moves[static_cast<std::size_t>(j)];
    const double dist = std::abs(mv.to_m - mv.from_m), dir = mv.to_m > mv.from_m ? 1.0 : -1.0;
    const double travelled = config_.nu_s_mps * std::max(t, 0.0);
    pos(mv.segment) = mv.from_m + dir * std::min(travelled, dist);
    if (travelled < dist) vel(mv.segment) = dir * config_.nu_s_mps;
  }
}

void TipProgrammer::state_at(const TipProgram& p, double t, Offsets& pos, Offsets& vel) const noexcept {
  for (int k = 0; k < p.phase_count; ++k) {
    const ProgramPhase& ph = p.phases[static_cast<std::size_t>(k)];
    if (t < ph.duration_s) return phase_state(ph, t, pos, vel);
    t -= ph.duration_s;
  }
  // The advance: every segment forward together at nu_all for m.
  const double adv = std::clamp(t * config_.nu_all_mps, 0.0, p.advance_m);
  pos = p.end_m + Offsets::Constant(adv);
  vel = Offsets::Constant(adv < p.advance_m ? config_.nu_all_mps : 0.0);
}

PermissibilityCheck TipProgrammer::verify_phase(const ProgramPhase& ph, double lead, double& t_bad) const noexcept {
  // Exact verification. Positions are piecewise linear in time; the conditions can change only
  // where a move ends or where two segments' positions differ by 0 or +-tolerance. Between such
  // events the ordering and the velocities are constant, so checking every event time and the
  // midpoint between consecutive events checks every instant. A uniform grid is added on top.
  constexpr std::size_t kMaxEvents = 160;
  std::array<double, kMaxEvents> ev{};
  std::size_t n_ev = 0;
  auto add = [&](double t) {
    if (n_ev < kMaxEvents && t >= 0.0 && t <= ph.duration_s) ev[n_ev++] = t;
  };
  add(0.0);
  add(ph.duration_s);
  std::array<double, kSegments + 2> breaks{};
  std::size_t n_br = 0;
  breaks[n_br++] = 0.0;
  for (int j = 0; j < ph.count; ++j) {
    const SegmentMove& mv = ph.moves[static_cast<std::size_t>(j)];
    breaks[n_br++] = std::abs(mv.to_m - mv.from_m) / config_.nu_s_mps;
    add(breaks[n_br - 1]);
  }
  breaks[n_br++] = ph.duration_s;
  std::sort(breaks.begin(), breaks.begin() + static_cast<std::ptrdiff_t>(n_br));
  for (std::size_t b = 0; b + 1 < n_br; ++b) {
    const double t0 = breaks[b], t1 = breaks[b + 1];
    if (t1 <= t0) continue;
    Offsets p0, v;
    phase_state(ph, t0, p0, v);
    for (int a = 0; a < kSegments; ++a)
      for (int c = a + 1; c < kSegments; ++c) {
        const double dv = v(a) - v(c);
        if (dv == 0.0) continue;
        for (const double gap : {0.0, kTol, -kTol}) add(t0 + (gap - (p0(a) - p0(c))) / dv);
      }
  }
  const int n_grid = config_.samples_per_phase;
  for (int k = 1; k < n_grid; ++k) add(ph.duration_s * static_cast<double>(k) / n_grid);
  std::sort(ev.begin(), ev.begin() + static_cast<std::ptrdiff_t>(n_ev));

  auto check_at = [&](double t) {
    Offsets pos, vel;
    phase_state(ph, t, pos, vel);
    PermissibilityCheck c = check_permissibility(*model_, pos, vel);
    if (c.ok() && std::abs(pos.maxCoeff() - lead) > kTol) c = {Permissibility::kTipMoved, -1};  // P3
    return c;
  };
  for (std::size_t k = 0; k < n_ev; ++k) {
    for (const double t : {ev[k], k + 1 < n_ev ? 0.5 * (ev[k] + ev[k + 1]) : ev[k]}) {
      const PermissibilityCheck c = check_at(t);
      if (!c.ok()) {
        t_bad = t;
        return c;
      }
    }
  }
  return {};
}

void TipProgrammer::merge_phases(TipProgram& p) const noexcept {
  const double lead = p.start_m.maxCoeff();
  int k = 0;
  while (k + 1 < p.phase_count) {
    const ProgramPhase& a = p.phases[static_cast<std::size_t>(k)];
    const ProgramPhase& b = p.phases[static_cast<std::size_t>(k) + 1];
    bool disjoint = a.count + b.count <= kSegments;
    for (int i = 0; i < a.count && disjoint; ++i)
      for (int j = 0; j < b.count; ++j)
        if (a.moves[static_cast<std::size_t>(i)].segment == b.moves[static_cast<std::size_t>(j)].segment) disjoint = false;
    if (!disjoint) {
      ++k;
      continue;
    }
    ProgramPhase m = a;  // b's segments do not move during a, so their start positions hold
    for (int j = 0; j < b.count; ++j) m.moves[static_cast<std::size_t>(m.count++)] = b.moves[static_cast<std::size_t>(j)];
    m.duration_s = std::max(a.duration_s, b.duration_s);
    double t_bad = 0.0;
    if (!verify_phase(m, lead, t_bad).ok()) {
      ++k;
      continue;
    }
    p.phases[static_cast<std::size_t>(k)] = m;
    for (int j = k + 1; j + 1 < p.phase_count; ++j) p.phases[static_cast<std::size_t>(j)] = p.phases[static_cast<std::size_t>(j) + 1];
    --p.phase_count;
  }
}

Offsets OffsetDiscrepancy::correction_of(const Eigen::Vector2d& bend_integral) const noexcept {
  Offsets c = Offsets::Zero();
  if (model_ == nullptr) return c;
  const double rho = model_->config().centroid_radius_m;
  for (int i = 0; i < kSegments; ++i) c(i) = rho * model_->segment_direction(i).dot(bend_integral);
  return c;
}

}  // namespace pbn
