// The bench controller in target mode (Section VI.C): the goal of each cycle is the target's
// newest reading from PBN_TARGET, and the point steered to is its prediction (TargetPredictor,
// the scenario's target.predict), as in the simulator. docs/bench.md, "Target mode".
#include "pbn/bench/bench_controller.hpp"

namespace pbn {

void BenchController::choose_goal(const Eigen::Matrix4d& pose, double lead_m) noexcept {
  if (!target_mode_) {
    goal_m_ = aim_m_ = path_->end();
    return;
  }
  goal_m_ = target_.position_m();  // fresh: a cycle starts only with a fresh reading (cycle())
  aim_m_ = predictor_.aim(goal_m_, pose.block<3, 1>(0, 3), lead_m);
}

void BenchController::supervise_target(double t) noexcept {
  if (!target_mode_ || state_ == BenchState::kFault) return;
  const bool inserting = state_ == BenchState::kProgramming || state_ == BenchState::kAdvancing || state_ == BenchState::kHolding;
  if (!inserting) return;
  const double silent = target_.silent_s(t, t_state_s_);
  if (silent > cfg_.target.silence_fault_s)
    fault(t, "target-silent", "no valid target reading on PBN_TARGET for %.2f s (limit %.2f s, target.silence_fault_s; %llu refused)",
          silent, cfg_.target.silence_fault_s, static_cast<unsigned long long>(target_.counts().received - target_.counts().accepted));
}

double BenchController::tip_error_m(const Eigen::Vector3d& tip_m) const noexcept {
  if (!target_mode_) return path_->closest_point(tip_m, closest_chunk_).distance_m;
  return target_.have() ? (tip_m - target_.position_m()).norm() : 0.0;
}

}  // namespace pbn
