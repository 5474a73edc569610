#include "pbn/bench/replay.hpp"

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>

#include "pbn/bench/run_record.hpp"
#include "pbn/bench/telemetry.hpp"
#include "pbn/control/controller.hpp"
#include "pbn/controller_state_t.hpp"
#include "pbn/fbg_peaks_t.hpp"
#include "pbn/fbg_reference_t.hpp"
#include "pbn/run_record_t.hpp"
#include "pbn/sensing/pipeline.hpp"
#include "pbn/control/insertion_cycle.hpp"
#include "pbn/control/target_prediction.hpp"
#include "pbn/sensing/curvature_feedback.hpp"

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
  const Mission& sc = cfg.mission;
  // Target mode (the scenario's [target]): no path; each cycle's goal is the target reading the
  // controller logged with its guidance step, and the aim is predicted again from it.
  const bool target_mode = sc.target.enabled;
  std::optional<ReferencePath> path;
  if (!target_mode) path.emplace(sc.build_path());
  const ReferencePath* path_ptr = target_mode ? nullptr : &*path;
  TargetPredictor predictor(sc.target.prediction);
  // The same objects as the bench controller: the pipeline, the feedback and the cycle.
  PbnModel model;
  model.configure(sc.controller.needle);
  auto pipe = std::make_unique<SensingPipeline>();
  pipe->configure(sc.sensor, ReferenceWavelengths::nominal(sc.sensor), sc.start_pose());
  SensedCurvatureFeedback feedback;
  feedback.configure(sc.run.curvature_feedback, model, sc.run.residual_alpha, sc.run.adaptive, *pipe, sc.run.reconstructed_prediction);
  const CycleRules rules = sc.cycle_rules(path_ptr);
  auto seq = std::make_unique<InsertionCycle>();
  seq->configure(sc.controller, path_ptr, rules, feedback);
  bool advancing = false;
  auto four = [](const double* v) {
    Offsets o;
    for (int i = 0; i < 4; ++i) o(i) = v[i];
    return o;
  };
  ReplayReport R;
  InterrogatorSample sample;
  auto diff2 = [](const ptf::Curvature& a, const double* b) { return std::max(std::abs(a.x() - b[0]), std::abs(a.y() - b[1])); };
  while (const lcm::LogEvent* ev = log.readNextEvent()) {
    ++R.events;
    if (ev->channel == channel::kRunRecord) {
      // The run's record: a log recorded with another mission cannot be reproduced, so it is refused.
      pbn::run_record_t m;
      if (!decode(*ev, m)) throw std::runtime_error(file + ": its run record (PBN_RUN_RECORD) cannot be decoded");
      const std::string diff = first_difference(m.mission, mission_text(sc));
      if (!diff.empty())
        throw std::runtime_error(file + " was recorded by " + m.program + " on " + m.host + " at " + m.started_utc + " with " +
                                 m.bench_config_file + " and " + m.scenario_file + ", whose mission differs from " + cfg.file + "'s (" +
                                 cfg.scenario_file + "): " + diff + ". Replay it with the configuration it was recorded with.");
      R.record = m.program + (m.source.empty() ? "" : " (" + m.source + ")") + " on " + m.host + " at " + m.started_utc;
      continue;
    }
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
      feedback.reset();
      seq->reset(pipe->estimate().tip_curvature);
      predictor.reset();
      advancing = false;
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
      feedback.on_estimate(e);
      ++R.samples;
    } else if (ev->channel == channel::kController) {
      pbn::controller_state_t m;
      if (!decode(*ev, m)) {
        ++R.undecodable;
        continue;
      }
      // Each logged decision is taken again by the cycle from the logged inputs: the offsets
      // (o_m) and distal positions (s_distal_m) the bench started from.
      const Offsets o = four(m.o_m), sd = four(m.s_distal_m);
      switch (m.kind) {
        case pbn::controller_state_t::KIND_GUIDE: {
          if (advancing) seq->end_advance();
          advancing = false;
          const Eigen::Matrix4d& pose = pipe->estimate().tip_pose;
          const Eigen::Vector3d goal = target_mode ? Eigen::Vector3d(m.goal_m[0], m.goal_m[1], m.goal_m[2]) : path->end();
          const Eigen::Vector3d aim = target_mode ? predictor.aim(goal, pose.block<3, 1>(0, 3), sd.maxCoeff()) : goal;
          for (int i = 0; i < 3; ++i) R.max_aim_diff = std::max(R.max_aim_diff, std::abs(aim(i) - m.aim_m[i]));
          const CycleStart& cs = seq->start(pose, goal, sd.maxCoeff(), target_mode ? &aim : nullptr);  // Algorithm 1 again
          if (cs.done()) ++R.decision_mismatches;
          R.max_cd_diff = std::max(R.max_cd_diff, diff2(seq->cd(), m.cd_per_m));
          ++R.guides;
          break;
        }
        case pbn::controller_state_t::KIND_COMMAND: {
          if (seq->tick(o, &sd) != TickAction::kCommand) ++R.decision_mismatches;
          R.max_c_diff = std::max(R.max_c_diff, diff2(seq->c_meas(), m.c_meas_per_m));
          for (int i = 0; i < 4; ++i) R.max_od_diff = std::max(R.max_od_diff, std::abs(seq->last_llc().qp.o(i) - m.od_m[i]));
          ++R.commands;
          break;
        }
        case pbn::controller_state_t::KIND_OBSERVE: {
          seq->observe(o);  // o_m: the offsets achieved
          R.max_u_diff = std::max(R.max_u_diff, diff2(seq->u_achieved(), m.u_achieved_per_m));
          const Controller& ctl = seq->controller();
          R.max_zeta_diff = std::max({R.max_zeta_diff, diff2(ctl.adrc().zeta1(), m.zeta1_per_m), diff2(ctl.adrc().zeta2(), m.zeta2)});
          ++R.observes;
          break;
        }
        case pbn::controller_state_t::KIND_ADVANCE: {
          if (seq->tick(o, &sd) != TickAction::kAdvance) ++R.decision_mismatches;
          R.max_c_diff = std::max(R.max_c_diff, diff2(seq->c_meas(), m.c_meas_per_m));
          seq->begin_advance(m.advance_from_m, sd);
          advancing = true;
          ++R.advances;
          break;
        }
        default: break;
      }
    }
  }
  constexpr double kTol = 1e-9;
  R.reproduced = R.guides > 0 && R.undecodable == 0 && R.decision_mismatches == 0 && R.max_cd_diff <= kTol && R.max_c_diff <= kTol &&
                 R.max_od_diff <= kTol && R.max_u_diff <= kTol && R.max_zeta_diff <= kTol && R.max_aim_diff <= kTol;
  char buf[768];
  std::snprintf(buf, sizeof buf,
                "replay %s: %ld events, %ld interrogator samples, %ld guidance steps, %ld commands, %ld observer updates, %ld advances\n"
                "  max |c^d - logged| = %.3g 1/m, max |c - logged| = %.3g 1/m, max |o^d - logged| = %.3g m, max |u - logged| = %.3g 1/m, "
                "max |zeta - logged| = %.3g, max |aim - logged| = %.3g m; %ld decisions differ\n"
                "  %s\n",
                file.c_str(), R.events, R.samples, R.guides, R.commands, R.observes, R.advances, R.max_cd_diff, R.max_c_diff, R.max_od_diff,
                R.max_u_diff, R.max_zeta_diff, R.max_aim_diff, R.decision_mismatches,
                R.reproduced ? "every decision reproduced" : "NOT reproduced");
  R.summary = buf;
  R.summary += R.record.empty() ? "  no run record in the log (recorded before pbn logged one): the configuration was not checked\n"
                                : "  recorded by " + R.record + "; its mission matches the configuration\n";
  return R;
}

}  // namespace pbn
