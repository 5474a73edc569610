#include "pbn/bench/telemetry_pack.hpp"

#include <algorithm>
#include <cstdarg>

namespace pbn::telemetry {
namespace {
void copy2(double* d, const ptf::Curvature& c) { d[0] = c.x(), d[1] = c.y(); }
void copy4(double* d, const Offsets& o) {
  for (int i = 0; i < 4; ++i) d[i] = o(i);
}
}  // namespace

void Sink::event(double t, BenchState s, Severity severity, const char* code, const rt::DeferredText& text) noexcept {
  TelemetryRecord* r = claim(TelemetryRecord::kEvent, t, s);
  if (r == nullptr) return;
  r->event.severity = severity;
  r->event.code = code;
  r->event.text = text;
  commit();
}

void Sink::event(double t, BenchState s, Severity severity, const char* code, const char* fmt, ...) noexcept {
  rt::DeferredText text;
  va_list ap;
  va_start(ap, fmt);
  text.vset(fmt, ap);
  va_end(ap);
  event(t, s, severity, code, text);
}

void pack_peaks(PeaksRecord& p, const InterrogatorSample& s, const Offsets& depths_m) noexcept {
  p.sample_number = static_cast<std::int64_t>(s.sequence);
  p.channels = s.channels;
  p.n = 0;
  p.truncated = false;
  for (int c = 0; c < s.channels; ++c) {
    int k = s.peak_count[static_cast<std::size_t>(c)];
    if (p.n + k > kTelemetryPeaks) k = kTelemetryPeaks - p.n, p.truncated = true;
    p.counts[c] = static_cast<std::int16_t>(k);
    for (int i = 0; i < k; ++i) p.nm[p.n++] = s.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(i)];
  }
  copy4(p.depths_m, depths_m);
}

void pack_reference(ReferenceRecord& r, const SensorConfig& sc, const ReferenceWavelengths& ref) noexcept {
  r.fibers = sc.fibers, r.gratings = sc.gratings, r.cores = sc.cores;
  int k = 0;
  for (int f = 0; f < sc.fibers; ++f)
    for (int g = 0; g < sc.gratings; ++g)
      for (int c = 0; c < sc.cores; ++c)
        r.nm[k++] = ref.nm[static_cast<std::size_t>(f)][static_cast<std::size_t>(c)][static_cast<std::size_t>(g)];
}

void pack_controller(ControllerRecord& c, DecisionKind kind, const InsertionCycle& seq, const DecisionContext& ctx) noexcept {
  const LlcResult& l = seq.last_llc();
  c.kind = static_cast<std::int8_t>(kind);
  c.cycle = seq.counters().cycles;
  c.tick = seq.ticks();
  copy2(c.cd, seq.cd());
  copy2(c.c_meas, seq.c_meas());
  copy2(c.zeta1, l.zeta1);
  copy2(c.zeta2, l.zeta2);
  copy2(c.u, l.adrc.u);
  copy2(c.u_ach, seq.u_achieved());
  copy4(c.od, l.qp.o);
  copy4(c.o, kind == DecisionKind::kObserve ? seq.o_after() : seq.o_before());
  copy4(c.s, *ctx.s_distal_m);
  copy4(c.l_set, *ctx.l_setpoint_m);
  const Eigen::Vector3d& ps = seq.controller().last_guidance().pseudo_target;
  for (int i = 0; i < 3; ++i) c.pseudo[i] = ps(i), c.goal[i] = (*ctx.goal_m)(i), c.aim[i] = (*ctx.aim_m)(i);
  c.e_pos = ctx.e_pos_m;
  c.adv_from = ctx.advance_from_m;
  c.adv_to = ctx.advance_to_m;
  c.saturated = l.qp.saturated;
}

void pack_drives(DrivesRecord& d, const canopen::DriveNetwork& net, const can::Bus& bus, const std::array<double, kSegments>& home_m,
                 double t) noexcept {
  for (int i = 0; i < kSegments; ++i) {
    const canopen::DriveStatus& s = net.link(i).status();
    d.node[i] = static_cast<std::int16_t>(net.link(i).config().node_id);
    d.statusword[i] = static_cast<std::int16_t>(s.statusword);
    d.controlword[i] = static_cast<std::int16_t>(s.controlword);
    d.emcy[i] = static_cast<std::int16_t>(s.last_emcy);
    d.phase[i] = static_cast<std::uint8_t>(s.phase);
    d.cia[i] = static_cast<std::uint8_t>(s.state);
    d.pos_m[i] = s.position_m - home_m[static_cast<std::size_t>(i)];
    d.target_m[i] = s.target_m - home_m[static_cast<std::size_t>(i)];
    d.hb_age_s[i] = s.last_heartbeat_s < 0 ? -1.0 : t - s.last_heartbeat_s;
  }
  const can::BusCounters& bc = bus.counters();
  d.bus_state = static_cast<std::uint8_t>(bus.state());
  d.tx = static_cast<std::int64_t>(bc.tx);
  d.rx = static_cast<std::int64_t>(bc.rx);
  d.tx_full = static_cast<std::int64_t>(bc.tx_queue_full);
  d.err_frames = static_cast<std::int64_t>(bc.error_frames);
}

void pack_shape(ShapeRecord& s, const ShapeEstimate& e, const Eigen::Vector3d* pts, int n, double e_pos_m) noexcept {
  s.valid = e.valid;
  for (int i = 0; i < 3; ++i) s.tip_p[i] = e.tip_pose(i, 3);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) s.tip_R[3 * i + j] = e.tip_pose(i, j);
  copy2(s.tip_c, e.tip_curvature);
  s.depth_m = e.tip_depth_m;
  s.e_pos_m = e_pos_m;
  s.n = std::min(n, kTelemetryShapePoints);
  for (int k = 0; k < s.n; ++k)
    for (int i = 0; i < 3; ++i) s.pts[k][i] = pts[k](i);
}

void pack_stats(StatsRecord& s, const rt::ExecutiveStats& x, const rt::ExecutiveSetup* setup, double rate_hz,
                const interrogator::ReceiverCounters& rc, std::uint64_t dropped) noexcept {
  s.rate_hz = rate_hz;
  s.cycles = static_cast<std::int64_t>(x.cycles);
  s.overruns = static_cast<std::int64_t>(x.overruns);
  s.p50 = x.latency.quantile(0.5);
  s.p99 = x.latency.quantile(0.99);
  s.p999 = x.latency.quantile(0.999);
  s.max = x.latency.max_ns();
  s.max_cycle = x.max_cycle_ns;
  std::int64_t over = 0;
  for (int i = 0; i <= rt::LatencyHistogram::kBins; ++i) {
    const auto v = static_cast<std::int64_t>(x.latency.bins()[static_cast<std::size_t>(i)]);
    if (i < 200)
      s.bins[i] = v;
    else
      over += v;
  }
  s.bins[200] = over;
  s.dropped = static_cast<std::int64_t>(dropped);
  s.accepted = static_cast<std::int64_t>(rc.accepted);
  s.invalid = static_cast<std::int64_t>(rc.invalid + rc.wrong_source);
  s.lost = static_cast<std::int64_t>(rc.lost);
  s.stale = static_cast<std::int64_t>(rc.stale + rc.duplicates);
  s.fifo = setup != nullptr && setup->fifo;
  s.locked = setup != nullptr && setup->memory_locked;
}

}  // namespace pbn::telemetry
