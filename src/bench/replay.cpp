#include "pbn/bench/replay.hpp"

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include "pbn/bench/telemetry.hpp"
#include "pbn/control/controller.hpp"
#include "pbn/controller_state_t.hpp"
#include "pbn/fbg_peaks_t.hpp"
#include "pbn/fbg_reference_t.hpp"
#include "pbn/sensing/pipeline.hpp"
#include "pbn/sensing/potential_estimator.hpp"

namespace pbn {
namespace {

// LCM's generated decoders size their arrays from counts in the data before checking them
// against the buffer: a hostile count throws std::length_error or allocates gigabytes. The counts
// are peeked (LCM is big-endian, after the 8-byte fingerprint) and bounded first, and any
// exception is a failed decode.
std::int64_t peek(const lcm::LogEvent& ev, int offset, int bytes) {
  if (offset < 0 || offset + bytes > ev.datalen) return -1;
  const auto* p = static_cast<const std::uint8_t*>(ev.data) + offset;
  std::uint64_t u = 0;
  for (int i = 0; i < bytes; ++i) u = (u << 8) | p[i];
  const std::uint64_t sign = std::uint64_t{1} << (8 * bytes - 1);
  return (u & sign) ? static_cast<std::int64_t>(u) - static_cast<std::int64_t>(sign << 1) : static_cast<std::int64_t>(u);
}
template <typename M>
bool decode(const lcm::LogEvent& ev, M& m) {
  try {
    return m.decode(ev.data, 0, ev.datalen) >= 0;
  } catch (const std::exception&) {
    return false;
  }
}
bool plausible_peaks(const lcm::LogEvent& ev) {
  const std::int64_t channels = peek(ev, 8 + 24, 2);  // after utime, t_s, sample_number
  if (channels < 0 || channels > kMaxChannels) return false;
  const std::int64_t peaks = peek(ev, 8 + 26 + 2 * static_cast<int>(channels), 4);
  return peaks >= 0 && peaks <= static_cast<std::int64_t>(kMaxChannels) * kMaxPeaksPerChannel;
}
bool plausible_reference(const lcm::LogEvent& ev) {
  const std::int64_t values = peek(ev, 8 + 8 + 6, 4);  // after utime, fibers, gratings, cores
  return values >= 0 && values <= static_cast<std::int64_t>(kMaxFibers) * kMaxGratings * kMaxCores;
}

}  // namespace

ReplayReport replay_log(const BenchConfig& cfg, const std::string& file) {
  lcm::LogFile log(file, "r");
  if (!log.good()) throw std::runtime_error(file + ": cannot read the LCM log");
  const Scenario& sc = cfg.scenario;
  const ReferencePath path = sc.build_path();
  auto ctl = std::make_unique<Controller>();
  ctl->configure(sc.controller, &path);
  auto pipe = std::make_unique<SensingPipeline>();
  pipe->configure(sc.sensor, ReferenceWavelengths::nominal(sc.sensor), sc.start_pose());
  PotentialCurvatureEstimator est;
  est.configure(ctl->model(), sc.run.residual_alpha);
  const bool reconstructed = sc.run.curvature_feedback == CurvatureFeedback::kReconstructed;
  ReplayReport R;
  InterrogatorSample sample;
  auto diff2 = [](const ptf::Curvature& a, const double* b) { return std::max(std::abs(a.x() - b[0]), std::abs(a.y() - b[1])); };
  while (const lcm::LogEvent* ev = log.readNextEvent()) {
    ++R.events;
    if (ev->channel == channel::kReference) {
      pbn::fbg_reference_t m;
      if (!plausible_reference(*ev) || !decode(*ev, m) || m.fibers != sc.sensor.fibers || m.gratings != sc.sensor.gratings ||
          m.cores != sc.sensor.cores || m.num_values != m.fibers * m.gratings * m.cores) {
        ++R.undecodable;
        continue;
      }
      ReferenceWavelengths ref = ReferenceWavelengths::nominal(sc.sensor);
      int k = 0;
      for (int f = 0; f < m.fibers; ++f)
        for (int g = 0; g < m.gratings; ++g)
          for (int c = 0; c < m.cores; ++c)
            ref.nm[static_cast<std::size_t>(f)][static_cast<std::size_t>(c)][static_cast<std::size_t>(g)] =
                m.wavelength_nm[static_cast<std::size_t>(k++)];
      pipe->set_reference(ref);
      pipe->reset();
      est.reset();
      ctl->reset(pipe->estimate().tip_curvature);
    } else if (ev->channel == channel::kPeaks) {
      pbn::fbg_peaks_t m;
      // A log is input from outside: the counts must describe the wavelength array exactly.
      bool ok = plausible_peaks(*ev) && decode(*ev, m) && m.num_channels >= 0 && m.num_channels <= kMaxChannels;
      long total = 0;
      for (int c = 0; ok && c < m.num_channels; ++c) {
        const int k = m.peak_count[static_cast<std::size_t>(c)];
        ok = k >= 0 && k <= kMaxPeaksPerChannel;
        total += k;
      }
      if (!ok || total != m.num_peaks) {
        ++R.undecodable;
        continue;
      }
      sample.clear();
      sample.channels = m.num_channels;
      sample.sequence = static_cast<std::uint64_t>(m.sample_number);
      int k = 0;
      for (int c = 0; c < m.num_channels; ++c)
        for (int i = 0; i < m.peak_count[static_cast<std::size_t>(c)]; ++i)
          sample.add_peak(c, m.wavelength_nm[static_cast<std::size_t>(k++)]);
      Offsets d;
      for (int i = 0; i < 4; ++i) d(i) = m.segment_tip_depth_m[i];
      const ShapeEstimate& e = pipe->update(sample, d, m.t_s);
      if (e.deepest_measured_m >= 0.0) est.measure(e.deepest_measured_m, e.tip_curvature);
      ++R.samples;
    } else if (ev->channel == channel::kController) {
      pbn::controller_state_t m;
      if (!decode(*ev, m)) {
        ++R.undecodable;
        continue;
      }
      switch (m.kind) {
        case pbn::controller_state_t::KIND_GUIDE: {
          const ptf::Curvature cd = ctl->guide(pipe->estimate().tip_pose).cd;  // Algorithm 1 again
          R.max_cd_diff = std::max(R.max_cd_diff, diff2(cd, m.cd_per_m));
          ++R.guides;
          break;
        }
        case pbn::controller_state_t::KIND_COMMAND: {
          Offsets o;
          for (int i = 0; i < 4; ++i) o(i) = m.o_m[i];
          const ptf::Curvature c = reconstructed ? pipe->estimate().tip_curvature : est.estimate(o);
          R.max_c_diff = std::max(R.max_c_diff, diff2(c, m.c_meas_per_m));
          const LlcResult& r = ctl->llc_command(c, o);
          for (int i = 0; i < 4; ++i) R.max_od_diff = std::max(R.max_od_diff, std::abs(r.qp.o(i) - m.od_m[i]));
          ++R.commands;
          break;
        }
        case pbn::controller_state_t::KIND_OBSERVE: {
          const ptf::Curvature c(m.c_meas_per_m[0], m.c_meas_per_m[1]), u(m.u_achieved_per_m[0], m.u_achieved_per_m[1]);
          ctl->llc_observe(c, u);
          R.max_zeta_diff = std::max({R.max_zeta_diff, diff2(ctl->adrc().zeta1(), m.zeta1_per_m), diff2(ctl->adrc().zeta2(), m.zeta2)});
          ++R.observes;
          break;
        }
        case pbn::controller_state_t::KIND_ADVANCE: {
          pipe->note_advance(m.advance_from_m, m.advance_to_m, ptf::Curvature(m.c_meas_per_m[0], m.c_meas_per_m[1]));
          Offsets sd;
          for (int i = 0; i < 4; ++i) sd(i) = m.s_distal_m[i];
          est.note_advance(m.advance_from_m, m.advance_to_m, ctl->model().curvature(relative_offsets(sd)));
          ++R.advances;
          break;
        }
        default: break;
      }
    }
  }
  constexpr double kTol = 1e-9;
  R.reproduced = R.guides > 0 && R.undecodable == 0 && R.max_cd_diff <= kTol && R.max_c_diff <= kTol && R.max_od_diff <= kTol &&
                 R.max_zeta_diff <= kTol;
  char buf[768];
  std::snprintf(buf, sizeof buf,
                "replay %s: %ld events, %ld interrogator samples, %ld guidance steps, %ld commands, %ld observer updates, %ld advances\n"
                "  max |c^d - logged| = %.3g 1/m, max |c - logged| = %.3g 1/m, max |o^d - logged| = %.3g m, max |zeta - logged| = %.3g\n"
                "  %s\n",
                file.c_str(), R.events, R.samples, R.guides, R.commands, R.observes, R.advances, R.max_cd_diff, R.max_c_diff, R.max_od_diff,
                R.max_zeta_diff, R.reproduced ? "every decision reproduced" : "NOT reproduced");
  R.summary = buf;
  return R;
}

}  // namespace pbn
