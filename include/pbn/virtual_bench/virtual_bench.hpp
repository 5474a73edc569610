#pragma once
// The bench hardware as one object (pbn-virtual-bench, and in-process tests): four simulated
// EPOS4 nodes on a CAN bus, the needle-tissue plant of the simulator driven by the drives' true
// positions (insertion lengths plus the true distal discrepancy), and an FBG interrogator that
// sends pbn datagrams or serves an instrument's TCP stream (InterrogatorServer) at the
// instrument's rate, with faults and network impairments on schedule.

#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "pbn/bench/bench_config.hpp"
#include "pbn/can/can_bus.hpp"
#include "pbn/canopen/simulated_drive.hpp"
#include "pbn/sim/needle_plant.hpp"
#include "pbn/virtual_bench/interrogator_server.hpp"

namespace pbn {

/// A scheduled fault: KIND[:ARG[:ARG]]@t=SECONDS | @depth=MM (docs/bench.md lists the kinds).
struct VirtualFault {
  std::string kind, spec;
  std::vector<std::string> args;
  double at_t = -1.0, at_depth_m = -1.0;
  bool fired = false;
};
/// Throws std::runtime_error naming the spec and what is wrong.
VirtualFault parse_virtual_fault(const std::string& spec);

struct TruthRow {
  double t_s, depth_m;
  Eigen::Vector3d tip_m;
  double e_pos_m;            ///< to the path, or (target mode) to the target
  int insertion;             ///< 0 for the first; a new one begins when the needle goes in again after a retract
  Eigen::Vector3d target_m;  ///< target mode: where the target is (NaN in path mode)
};

class VirtualBench {
 public:
  /// bus: the virtual bench's end of the CAN bus. Throws on a bad configuration or socket.
  VirtualBench(const BenchConfig& cfg, can::Bus& bus, const Impairments& imp, std::vector<VirtualFault> faults);
  ~VirtualBench();
  /// One step of 1 / virtual_bench.rate_hz physical seconds at time t.
  void step(double t);
  /// The controller has been silent on the bus for this long (and no bus-off is in progress).
  double controller_silence_s(double t) const { return controller_seen_ && busoff_until_ < 0 ? t - last_rx_t_ : 0.0; }

  const NeedlePlant& plant() const { return plant_; }
  /// The reference path; nullptr in target mode.
  const ReferencePath* path() const { return path_ ? &*path_ : nullptr; }
  /// Target mode (the scenario's [target]): the target moves by target.ratio x the true tip's
  /// advance along z, in the direction target.direction_deg (Section VI.C, as the simulator).
  bool target_mode() const { return world_.target.enabled; }
  const Eigen::Vector3d& target_m() const { return target_m_; }
  /// Target mode: true every 1 / virtual_bench.target_hz unless a target-silence fault holds it:
  /// time to publish target_m() on PBN_TARGET.
  bool target_due(double t);
  const std::vector<canopen::SimulatedDrive>& drives() const { return drives_; }
  std::vector<canopen::SimulatedDrive>& drives() { return drives_; }
  const std::vector<TruthRow>& truth() const { return rows_; }
  const std::vector<std::string>& events() const { return events_; }
  /// JSON with the true tip's errors, the datagram counts and the drives' final state.
  std::string metrics_json(double t) const;
  bool drives_stopped() const;

 private:
  void inject(VirtualFault& f, double t);
  /// One period of the hardware ending at t: the drives, the needle, the permissibility check.
  void move(double t, can::Bus& bus);
  /// The true tip's distance to the path, or to the target [m].
  double true_error_m(const Eigen::Vector3d& tip_m) const {
    return path_ ? path_->closest_point(tip_m, closest_chunk_).distance_m : (tip_m - target_m_).norm();
  }
  class Gate;
  BenchConfig cfg_;
  Scenario world_;  ///< the bench configuration's scenario file: the mission and its plant and noise
  std::unique_ptr<Gate> gate_;
  can::Bus& raw_;
  Impairments imp_;
  std::vector<VirtualFault> faults_;
  std::vector<canopen::SimulatedDrive> drives_;
  PbnModel model_;
  OffsetDiscrepancy truth_discrepancy_;
  std::optional<ReferencePath> path_;      ///< empty in target mode
  mutable std::size_t closest_chunk_ = 0;  ///< where the last true_error_m's search ended
  Eigen::Vector3d target_m_ = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  double next_target_ = 0.0, target_silent_until_ = -1.0, entry_z_m_ = 0.0;
  NeedlePlant plant_;
  FbgForwardModel fwd_;
  FbgForwardModel::ShapeFunction shape_;
  InterrogatorSample sample_;
  std::unique_ptr<InterrogatorServer> interrogator_;
  double inc_per_m_ = 1.0, dt_ = 1e-3, sample_dt_ = 0.02;
  double last_step_t_ = -1.0;  ///< physical s of the last step(), for the periods a stall skipped
  double next_sample_ = 0.0, silence_until_ = -1.0, busoff_until_ = -1.0, last_rx_t_ = -1.0, first_fault_t_ = -1.0;
  bool controller_seen_ = false;
  bool perm_violation_ = false;
  double lag_skew_s_ = 0.0;  // SYNC period + the drives' lag time constant: P1-P2's tolerance grows by speed x this
  /// The needle is being pulled back (or waits at the entry after it): the plant follows the lead
  /// back, the permissibility check (an insertion's rules) and the truth rows pause.
  bool retracted_ = false, out_ = false;  ///< out_: after the retract, every drive at insertion 0 or behind
  int insertion_ = 0;
  Offsets s_true_ = Offsets::Zero();
  std::vector<TruthRow> rows_;
  std::vector<std::string> events_;
};

}  // namespace pbn
