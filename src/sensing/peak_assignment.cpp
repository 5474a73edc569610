#include "pbn/sensing/peak_assignment.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace pbn {

ReferenceWavelengths ReferenceWavelengths::nominal(const SensorConfig& cfg) {
  ReferenceWavelengths r;
  for (int f = 0; f < cfg.fibers; ++f)
    for (int c = 0; c < cfg.cores; ++c)
      for (int g = 0; g < cfg.gratings; ++g) r.nm[f][c][g] = cfg.nominal_nm(f, g);
  return r;
}

void ReferenceWavelengths::save(const std::string& file, const SensorConfig& cfg) const {
  std::ofstream out(file);
  if (!out) throw std::runtime_error(file + ": cannot write the reference wavelengths");
  out << "fiber,core,grating,lambda_nm\n";
  out.precision(17);  // lossless round trip of a double
  for (int f = 0; f < cfg.fibers; ++f)
    for (int c = 0; c < cfg.cores; ++c)
      for (int g = 0; g < cfg.gratings; ++g) out << f << ',' << c << ',' << g << ',' << nm[f][c][g] << '\n';
  if (!out) throw std::runtime_error(file + ": write failed");
}

ReferenceWavelengths ReferenceWavelengths::load(const std::string& file, const SensorConfig& cfg) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file + ": cannot open the reference wavelengths");
  std::string line;
  std::getline(in, line);
  if (line.rfind("fiber,core,grating,lambda_nm", 0) != 0)
    throw std::runtime_error(file + ":1: the header must be fiber,core,grating,lambda_nm");
  ReferenceWavelengths r;
  std::array<std::array<std::array<bool, kMaxGratings>, kMaxCores>, kMaxFibers> seen{};
  int line_no = 1;
  static const char* const kField[] = {"fiber", "core", "grating", "lambda_nm"};
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::stringstream ss(line);
    std::string cell;
    double v[4];
    int n = 0;
    for (; n < 4 && std::getline(ss, cell, ','); ++n) {
      char* end = nullptr;
      v[n] = std::strtod(cell.c_str(), &end);
      if (end == cell.c_str() || !std::isfinite(v[n]))
        throw std::runtime_error(file + ":" + std::to_string(line_no) + ": " + kField[n] + " is not a number");
    }
    if (n != 4) throw std::runtime_error(file + ":" + std::to_string(line_no) + ": expected 4 fields");
    const int f = static_cast<int>(v[0]), c = static_cast<int>(v[1]), g = static_cast<int>(v[2]);
    const std::string at = file + ":" + std::to_string(line_no) + ": ";
    if (f < 0 || f >= cfg.fibers || f != v[0])
      throw std::runtime_error(at + "fiber must be in [0, " + std::to_string(cfg.fibers - 1) + "]");
    if (c < 0 || c >= cfg.cores || c != v[1]) throw std::runtime_error(at + "core must be in [0, " + std::to_string(cfg.cores - 1) + "]");
    if (g < 0 || g >= cfg.gratings || g != v[2])
      throw std::runtime_error(at + "grating must be in [0, " + std::to_string(cfg.gratings - 1) + "]");
    if (std::abs(v[3] - cfg.nominal_nm(f, g)) > 2.0)
      throw std::runtime_error(at + "lambda_nm must be within 2 nm of the nominal " + std::to_string(cfg.nominal_nm(f, g)));
    if (seen[f][c][g]) throw std::runtime_error(at + "grating listed twice");
    seen[f][c][g] = true;
    r.nm[f][c][g] = v[3];
  }
  for (int f = 0; f < cfg.fibers; ++f)
    for (int c = 0; c < cfg.cores; ++c)
      for (int g = 0; g < cfg.gratings; ++g)
        if (!seen[f][c][g])
          throw std::runtime_error(file + ": no reference for fiber " + std::to_string(f) + " core " + std::to_string(c) + " grating " +
                                   std::to_string(g));
  return r;
}

void SampleQuality::accumulate(const SampleQuality& q) noexcept {
  rejected = rejected || q.rejected;
  peaks += q.peaks;
  assigned += q.assigned;
  missing += q.missing;
  non_finite += q.non_finite;
  non_positive += q.non_positive;
  duplicate += q.duplicate;
  out_of_band += q.out_of_band;
  unassigned += q.unassigned;
  conflicts += q.conflicts;
}

namespace {

// Whether the first pass below would match every peak k to grating k (by position in the order of
// the predictions pr): n usable peaks for n gratings, ascending and distinct (at least 1e-4 nm
// apart, as its duplicate test wants), in the band [lo, hi] (lo > 0, so finite and positive), each
// within the window of its own grating, no farther from it than from the grating below (the merge
// moves up on a tie) and strictly nearer to it than to the grating above. The merge then moves
// from grating k-1 to k for peak k, stops there and claims it: no conflict, nothing dropped. The
// common case, and a fraction of the merge's work.
bool one_to_one(const double* peaks, const double* pr, int n, double win, double lo, double hi) noexcept {
  double prev = -1.0;
  for (int k = 0; k < n; ++k) {
    const double nm = peaks[k];
    if (!(nm >= lo && nm <= hi && nm - prev >= 1e-4)) return false;
    const double d = std::abs(pr[k] - nm);
    if (!(d < win)) return false;
    if (k > 0 && !(d <= std::abs(pr[k - 1] - nm))) return false;
    if (k + 1 < n && !(std::abs(pr[k + 1] - nm) > d)) return false;
    prev = nm;
  }
  return true;
}

// Every grating of a clean sample has a peak.
constexpr std::array<std::uint8_t, kMaxFibers* kMaxGratings> kEvery = [] {
  std::array<std::uint8_t, kMaxFibers * kMaxGratings> a{};
  for (auto& x : a) x = 1;
  return a;
}();

}  // namespace

void PeakAssigner::configure(const SensorConfig& cfg) {
  cfg.validate();
  cfg_ = cfg;
  band_lo_nm_ = 1e300;
  band_hi_nm_ = -1e300;
  for (int f = 0; f < cfg.fibers; ++f) {
    band_lo_nm_ = std::min(band_lo_nm_, cfg.nominal_nm(f, 0));
    band_hi_nm_ = std::max(band_hi_nm_, cfg.nominal_nm(f, cfg.gratings - 1));
  }
  // Strain moves a grating well beyond its reference (tracking follows it): keep a margin of
  // three steps, 7.2 nm by default, about 6e-3 strain or 170 1/m with d = 37 um.
  band_lo_nm_ -= 3.0 * cfg.wavelength_step_nm;
  band_hi_nm_ += 3.0 * cfg.wavelength_step_nm;
  n_gratings_ = cfg.fibers * cfg.gratings;
  set_reference(ReferenceWavelengths::nominal(cfg));
}

void PeakAssigner::set_reference(const ReferenceWavelengths& ref) noexcept {
  ref_ = ref;
  reset_tracking();
}

void PeakAssigner::reset_tracking() noexcept {
  for (int c = 0; c < cfg_.cores; ++c) {
    int k = 0;
    for (int f = 0; f < cfg_.fibers; ++f)
      for (int g = 0; g < cfg_.gratings; ++g, ++k) {
        ord_[c][k] = static_cast<std::uint16_t>(f << 8 | g);
        pred_[c][k] = ref_.nm[f][c][g];
      }
  }
}

SampleQuality PeakAssigner::assign(const InterrogatorSample& s, AssignedSample& out, const WavelengthTable* predicted,
                                   const WavelengthTable* uncertainty) noexcept {
  SampleQuality q;
  for (int f = 0; f < cfg_.fibers; ++f)
    for (int c = 0; c < cfg_.cores; ++c) out.valid[f][c].fill(0);
  if (s.channels != cfg_.cores) {
    q.rejected = true;
    q.missing = cfg_.fibers * cfg_.cores * cfg_.gratings;
    return q;
  }
  const double win = cfg_.assignment_window_nm;
  constexpr int kN = kMaxFibers * kMaxGratings;
  for (int c = 0; c < cfg_.cores; ++c) {
    const auto ck = static_cast<std::size_t>(c);
    // The channel's peaks.
    const int n = std::clamp(s.peak_count[ck], 0, kMaxPeaksPerChannel);
    q.peaks += n;
    const double* peaks = s.peaks_nm[ck].data();
    auto& ord = ord_[ck];
    auto& pr = pred_[ck];
    // A prediction that jumps from the tracked wavelength by more than half the window (a set
    // entering new tissue: a step tracking cannot follow) and is uncertain (the model's) gets a
    // wider window, and its grating is matched in the second pass, to the peaks the others left.
    // (The scratch arrays are cleared only as far as they are read: a zero-initialised array
    // costs a string store, whose start-up is a large part of a clean channel's time.)
    std::array<double, kN> wide;  // each grating's wide window (0: none), by position in ord
    std::fill_n(wide.begin(), n_gratings_, 0.0);
    bool any_wide = false;
    if (predicted != nullptr)
      for (int k = 0; k < n_gratings_; ++k) {
        const int f = ord[k] >> 8, g = ord[k] & 0xFF;
        const double p = (*predicted)[f][c][g];
        if (!std::isfinite(p)) continue;
        const double u = uncertainty != nullptr ? (*uncertainty)[f][c][g] : 0.0;
        const bool jumped = std::abs(p - pr[k]) > 0.5 * win;
        // (a NaN u fails both comparisons; an infinite one is refused after them)
        if (((u > 0.0 && jumped) || u < 0.0) && std::isfinite(u)) wide[k] = win + std::abs(u), any_wide = true;
        pr[k] = p;
      }
    // The gratings ordered by prediction (insertion sort: the order rarely changes).
    for (int a = 1; a < n_gratings_; ++a)
      for (int b = a; b > 0 && pr[b - 1] > pr[b]; --b)
        std::swap(ord[b - 1], ord[b]), std::swap(pr[b - 1], pr[b]), std::swap(wide[b - 1], wide[b]);
    // A clean sample (the common case) needs neither the sort nor the merge: peak k is grating k's.
    const bool clean = !any_wide && n == n_gratings_ && band_lo_nm_ > 0.0 && one_to_one(peaks, pr.data(), n, win, band_lo_nm_, band_hi_nm_);
    // The peaks, sorted (interrogators report them ascending; a copy is sorted if not).
    std::array<double, kMaxPeaksPerChannel> sorted;
    if (!clean && !std::is_sorted(peaks, peaks + n)) {
      std::copy(peaks, peaks + n, sorted.begin());
      std::sort(sorted.begin(), sorted.begin() + n, [](double a, double b) {
        return a < b || (std::isnan(b) && !std::isnan(a));  // NaN last, a strict weak order
      });
      peaks = sorted.data();
    }
    // The first pass's gratings: all of them in order (ps is pr), or, with wide windows, the
    // others (sure[] maps their positions back into ord).
    std::array<int, kN> sure;        // indices into ord of the gratings of the first pass, in order
    std::array<double, kN> ps_wide;  // their predictions, contiguous for the merge
    const double* ps = pr.data();
    int m = n_gratings_;
    if (any_wide) {
      m = 0;
      for (int k = 0; k < n_gratings_; ++k)
        if (wide[k] == 0.0) ps_wide[m] = pr[k], sure[m++] = k;
      ps = ps_wide.data();
    }

    // First pass: a merge of the sorted peaks with the sorted predictions, each peak to its
    // nearest grating within the window, order kept where two peaks want one grating.
    std::array<double, kN> best_d, best_nm;
    std::array<int, kN> best_i;
    std::array<std::uint8_t, kN> claimed;              // by position in sure[] (first pass), then by k
    std::array<std::uint8_t, kMaxPeaksPerChannel> ok;  // finite, positive, distinct, in band
    int n_ok = clean ? n : 0;
    if (!clean) {
      std::fill_n(claimed.begin(), m, 0);
      std::fill_n(ok.begin(), n, 0);
      double prev = -1.0;
      int j = 0;  // merge pointer into sure
      for (int i = 0; i < n; ++i) {
        const double nm = peaks[i];
        if (!std::isfinite(nm)) {
          ++q.non_finite;
          continue;
        }
        if (nm <= 0.0) {
          ++q.non_positive;
          continue;
        }
        if (std::abs(nm - prev) < 1e-4) {
          ++q.duplicate;
          continue;
        }
        prev = nm;
        if (nm < band_lo_nm_ || nm > band_hi_nm_) {
          ++q.out_of_band;
          continue;
        }
        ok[static_cast<std::size_t>(i)] = 1;
        ++n_ok;
        if (m == 0) continue;
        auto P = [&](int t) { return ps[t]; };
        double d = std::abs(P(j) - nm);  // to the merge's grating; it moves up while the next is no farther
        for (double next; j + 1 < m && (next = std::abs(P(j + 1) - nm)) <= d;) ++j, d = next;
        if (d >= win) continue;
        if (!claimed[j]) {
          claimed[j] = 1, best_d[j] = d, best_nm[j] = nm, best_i[j] = i;
          continue;
        }
        // Two peaks nearest one grating. Both lists are sorted, so keep the order: either the
        // earlier (lower) peak moves down to grating j-1, or this one moves up to j+1; take the
        // arrangement with the smaller total distance. Without a free neighbour, the nearer wins.
        ++q.conflicts;
        const double prev_nm = best_nm[j];
        const int prev_i = best_i[j];
        const double down = j > 0 && !claimed[j - 1] ? std::abs(P(j - 1) - prev_nm) : 1e300;
        const double up = j + 1 < m ? std::abs(P(j + 1) - nm) : 1e300;
        const double cost_down = down < win ? down + d : 1e300;    // prev -> j-1, this -> j
        const double cost_up = up < win ? best_d[j] + up : 1e300;  // prev -> j, this -> j+1
        if (cost_down < cost_up && cost_down < 1e300) {
          claimed[j - 1] = 1, best_d[j - 1] = down, best_nm[j - 1] = prev_nm, best_i[j - 1] = prev_i;
          best_d[j] = d, best_nm[j] = nm, best_i[j] = i;
        } else if (cost_up < 1e300) {
          ++j;
          claimed[j] = 1, best_d[j] = up, best_nm[j] = nm, best_i[j] = i;
        } else if (d < best_d[j]) {  // one of the two peaks is dropped: the farther
          best_d[j] = d, best_nm[j] = nm, best_i[j] = i;
        }
      }
    }
    // By grating position in ord: whether it has a peak, and which. Without wide windows the
    // first pass's arrays are that already; in a clean sample every grating has its own peak.
    const std::uint8_t* have = clean ? kEvery.data() : claimed.data();
    const double* nm_of = clean ? peaks : best_nm.data();
    std::array<std::uint8_t, kN> have_wide;
    std::array<double, kN> nm_wide;
    if (any_wide) {
      std::fill_n(have_wide.begin(), n_gratings_, 0);
      // Back from positions in sure[] to grating indices.
      std::array<std::uint8_t, kMaxPeaksPerChannel> used{};
      for (int t = 0; t < m; ++t)
        if (claimed[t]) have_wide[sure[t]] = 1, nm_wide[sure[t]] = best_nm[t], used[static_cast<std::size_t>(best_i[t])] = 1;

      // Second pass: each wide-window grating takes a peak left over, the nearest pairs (distance
      // over window) first.
      int n_cand = 0;
      for (int k = 0; k < n_gratings_; ++k) {
        if (wide[k] == 0.0) continue;
        for (int i = 0; i < n; ++i) {
          if (!ok[static_cast<std::size_t>(i)] || used[static_cast<std::size_t>(i)]) continue;
          const double d = std::abs(pr[k] - peaks[i]);
          if (d < wide[k] && n_cand < kMaxCandidates)
            cand_[static_cast<std::size_t>(n_cand++)] = {d / wide[k], static_cast<std::uint16_t>(k), static_cast<std::uint16_t>(i)};
        }
      }
      std::sort(cand_.begin(), cand_.begin() + n_cand, [](const Candidate& a, const Candidate& b) {
        return a.cost < b.cost || (a.cost == b.cost && (a.grating < b.grating || (a.grating == b.grating && a.peak < b.peak)));
      });
      for (int t = 0; t < n_cand; ++t) {
        const Candidate& cd = cand_[static_cast<std::size_t>(t)];
        if (have_wide[cd.grating] || used[cd.peak]) continue;
        have_wide[cd.grating] = used[cd.peak] = 1;
        nm_wide[cd.grating] = peaks[cd.peak];
      }
      have = have_wide.data();
      nm_of = nm_wide.data();
    }

    // Every peak is held by at most one grating (a conflict moves or drops one), so the usable
    // peaks no grating took are the usable ones less the gratings assigned.
    int assigned = 0;
    for (int k = 0; k < n_gratings_; ++k) {
      if (!have[k]) {
        ++q.missing;
        continue;
      }
      const int f = ord[k] >> 8, g = ord[k] & 0xFF;
      out.nm[f][c][g] = nm_of[k];
      out.valid[f][c][g] = 1;
      pr[k] = nm_of[k];
      ++assigned;
    }
    q.assigned += assigned;
    q.unassigned += n_ok - assigned;
  }
  return q;
}

void PeakAssigner::begin_tare() noexcept {
  for (auto& a : tare_sum_)
    for (auto& b : a) b.fill(0.0);
  for (auto& a : tare_n_)
    for (auto& b : a) b.fill(0);
  tare_samples_ = 0;
  reset_tracking();
}

void PeakAssigner::add_tare_sample(const InterrogatorSample& s) noexcept {
  AssignedSample a;
  if (assign(s, a).rejected) return;
  ++tare_samples_;
  for (int f = 0; f < cfg_.fibers; ++f)
    for (int c = 0; c < cfg_.cores; ++c)
      for (int g = 0; g < cfg_.gratings; ++g)
        if (a.valid[f][c][g]) tare_sum_[f][c][g] += a.nm[f][c][g], ++tare_n_[f][c][g];
}

TareResult PeakAssigner::finish_tare() const {
  if (tare_samples_ == 0) throw std::runtime_error("tare: no usable interrogator sample");
  TareResult r;
  r.reference = ref_;
  r.samples = tare_samples_;
  for (int f = 0; f < cfg_.fibers; ++f)
    for (int c = 0; c < cfg_.cores; ++c)
      for (int g = 0; g < cfg_.gratings; ++g) {
        if (2 * tare_n_[f][c][g] < tare_samples_) {
          // Seen in fewer than half the samples: a dead core or a lost grating. It keeps its old
          // reference; the sets it belongs to fit from their remaining cores.
          ++r.unseen_gratings;
          r.report += "fiber " + std::to_string(f) + " core " + std::to_string(c) + " grating " + std::to_string(g) + ": seen in " +
                      std::to_string(tare_n_[f][c][g]) + " of " + std::to_string(tare_samples_) + " samples\n";
          continue;
        }
        r.reference.nm[f][c][g] = tare_sum_[f][c][g] / tare_n_[f][c][g];
      }
  return r;
}

}  // namespace pbn
