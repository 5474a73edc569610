#pragma once
// Table III's and eq. (18)'s error statistics along the insertion, computed one way for the
// simulator, the kinematic loop, the bench controller and the virtual bench. docs/metrics.md
// defines them in words:
//  - depth-weighted (the figures reported as mean / std / max): the error at the first sample
//    reaching each 0.1 mm of new depth from the window's start on, so that a programming pause
//    (a third of the samples, the tip standing still) counts once, as Fig. 8 plots error
//    against depth;
//  - time-weighted (reported as time_*): every sample from the window's start on;
//  - the maximum is over every sample in the window, for both (a weight cannot change a maximum,
//    and skipping samples could hide a spike).
// A depth within 1 nm below a boundary belongs to it (a stop at 19.9999999 mm is at 20 mm).
// Real-time safe: add() allocates nothing.

namespace pbn {

struct ErrorSummary {
  double mean_m = 0.0, std_m = 0.0, max_m = 0.0;  ///< 0 when no sample
  long samples = 0;
};

class InsertionErrorStats {
 public:
  static constexpr double kDepthStep_m = 0.1e-3;     ///< one depth-weighted sample per this much new depth
  static constexpr double kDepthTolerance_m = 1e-9;  ///< a depth this close below a boundary is on it

  InsertionErrorStats() noexcept { reset(0.0); }
  explicit InsertionErrorStats(double window_from_m) noexcept { reset(window_from_m); }
  /// Forgets every sample; the window starts at window_from_m [m].
  void reset(double window_from_m) noexcept;
  /// One sample: the error [m] at the tip's insertion depth [m]. Non-finite values are ignored.
  void add(double depth_m, double error_m) noexcept;

  ErrorSummary depth_weighted() const noexcept {
    ErrorSummary s = depth_.summary();
    s.max_m = time_.max;
    return s;
  }
  ErrorSummary time_weighted() const noexcept { return time_.summary(); }
  double window_from_m() const { return from_m_; }

 private:
  struct Sums {
    double sum = 0.0, sum2 = 0.0, max = 0.0;
    long n = 0;
    void add(double e) noexcept;
    ErrorSummary summary() const noexcept;
  };
  double from_m_ = 0.0;
  double next_depth_m_ = 0.0;  // the next depth-weighted sample at or beyond this depth
  Sums depth_, time_;
};

}  // namespace pbn
