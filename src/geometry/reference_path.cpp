#include "pbn/geometry/reference_path.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "pbn/geometry/ptf.hpp"
#include "pbn/units.hpp"

namespace pbn {
namespace {

constexpr std::size_t kChunkSamples = 32;

// The sphere |x - c| = r cannot cross a ball (centre d from c) that lies wholly outside or
// wholly inside it.
bool misses(double d, double radius, double r) { return d - radius > r || d + radius < r; }

// The ball about the mean of points first..last (their indices) that holds them all, slightly
// inflated so that rounding never excludes a point that lies on it.
template <class Ball>
void bound(const std::vector<Eigen::Vector3d>& pts, std::size_t first, std::size_t last, Ball& b) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (std::size_t i = first; i <= last; ++i) c += pts[i];
  c /= static_cast<double>(last - first + 1);
  double r = 0.0;
  for (std::size_t i = first; i <= last; ++i) r = std::max(r, (pts[i] - c).norm());
  b.center = c;
  b.radius_m = r * (1.0 + 1e-12) + 1e-15;
  b.first = first;
  b.last = last;
}

std::string mm(double v_m) {
  std::ostringstream os;
  os << units::m_to_mm(v_m) << " mm";
  return os.str();
}

void check_sample(double sample_m) {
  if (!(sample_m > 0.0) || !std::isfinite(sample_m)) throw std::invalid_argument("path.sample_mm must be > 0 (got " + mm(sample_m) + ")");
}

// The samples a path of length_m holds at sample_m, refused beyond ReferencePath::kMaxSamples.
std::size_t sample_count(double length_m, double sample_m) {
  const double n = std::floor(length_m / sample_m + 1e-9);
  if (!(n < static_cast<double>(ReferencePath::kMaxSamples)))
    throw std::invalid_argument("path.sample_mm = " + mm(sample_m) + " would sample the " + mm(length_m) + " path " +
                                std::to_string(static_cast<unsigned long long>(std::min(n + 1.0, 1e18))) + " times; at most " +
                                std::to_string(ReferencePath::kMaxSamples) +
                                " (path.sample_mm >= " + mm(length_m / static_cast<double>(ReferencePath::kMaxSamples - 1)) + ")");
  return static_cast<std::size_t>(n);
}

// Linear resampling of a polyline by arc length at `step`, keeping the end point.
void resample(const std::vector<Eigen::Vector3d>& in, double step, std::vector<Eigen::Vector3d>& out, std::vector<double>& s_out) {
  std::vector<double> cum(in.size(), 0.0);
  for (std::size_t i = 1; i < in.size(); ++i) cum[i] = cum[i - 1] + (in[i] - in[i - 1]).norm();
  const double L = cum.back();
  const std::size_t n = sample_count(L, step);
  out.clear();
  s_out.clear();
  std::size_t j = 0;
  for (std::size_t k = 0; k <= n; ++k) {
    const double s = static_cast<double>(k) * step;
    while (j + 2 < in.size() && cum[j + 1] < s) ++j;
    const double seg = cum[j + 1] - cum[j];
    const double t = seg > 0.0 ? std::clamp((s - cum[j]) / seg, 0.0, 1.0) : 0.0;
    out.push_back(in[j] + t * (in[j + 1] - in[j]));
    s_out.push_back(s);
  }
  if (L - s_out.back() > 1e-12) {
    out.push_back(in.back());
    s_out.push_back(L);
  }
}

}  // namespace

ReferencePath::ReferencePath(std::vector<Eigen::Vector3d> pts, std::vector<double> s, double sample_m, double kappa_max,
                             const Eigen::Matrix4d& start_pose)
    : pts_(std::move(pts)), s_(std::move(s)), sample_m_(sample_m), kappa_max_per_m_(kappa_max), start_pose_(start_pose) {
  build_chunks();
}

void ReferencePath::build_chunks() {
  chunks_.clear();
  constexpr std::size_t kSubSamples = kChunkSamples / kSubChunks;
  for (std::size_t first = 0; first + 1 < pts_.size(); first += kChunkSamples) {
    const std::size_t last = std::min(first + kChunkSamples, pts_.size() - 1);
    Chunk ch{};
    bound(pts_, first, last, ch);
    for (int k = 0; k < kSubChunks; ++k) {
      const std::size_t a = std::min(first + k * kSubSamples, last), b = std::min(a + kSubSamples, last);
      Ball& sub = ch.sub[k];
      if (a < b)
        bound(pts_, a, b, sub);
      else
        sub = {pts_[a], 0.0, a, a};  // no segment
    }
    chunks_.push_back(ch);
  }
}

ReferencePath ReferencePath::from_sections(const std::vector<PathSection>& sections, const Eigen::Matrix4d& start_pose, double sample_m) {
  check_sample(sample_m);
  if (sections.empty()) throw std::invalid_argument("path.sections must hold at least one section");
  double total = 0.0, kmax = 0.0;
  for (std::size_t i = 0; i < sections.size(); ++i) {
    const PathSection& sec = sections[i];
    const std::string where = "path.sections[" + std::to_string(i) + "]";
    if (!(sec.length_m > 0.0) || !std::isfinite(sec.length_m))
      throw std::invalid_argument(where + ".length_mm must be > 0 (got " + mm(sec.length_m) + ")");
    if (!(sec.curvature_per_m >= 0.0) || !std::isfinite(sec.curvature_per_m))
      throw std::invalid_argument(where + ".curvature_per_m must be >= 0 and finite (got " + std::to_string(sec.curvature_per_m) + ")");
    if (!std::isfinite(sec.plane_rad)) throw std::invalid_argument(where + ".plane_deg must be finite");
    total += sec.length_m;
    kmax = std::max(kmax, sec.curvature_per_m);
  }
  if (sample_m > total) throw std::invalid_argument("path.sample_mm must not exceed the path length " + mm(total));

  // Section ends as exact PTF poses; samples at s = k * sample within the section containing s.
  std::vector<Eigen::Matrix4d> sec_start;
  std::vector<double> sec_s0;
  Eigen::Matrix4d X = start_pose;
  double s0 = 0.0;
  for (const PathSection& sec : sections) {
    sec_start.push_back(X);
    sec_s0.push_back(s0);
    X = ptf::advance(X, ptf::curvature_pair(sec.curvature_per_m, sec.plane_rad), sec.length_m);
    s0 += sec.length_m;
  }
  const Eigen::Vector3d end = X.block<3, 1>(0, 3);
  std::vector<Eigen::Vector3d> pts;
  std::vector<double> s;
  const std::size_t n = sample_count(total, sample_m);
  std::size_t k_sec = 0;
  for (std::size_t k = 0; k <= n; ++k) {
    const double sk = static_cast<double>(k) * sample_m;
    while (k_sec + 1 < sections.size() && sk >= sec_s0[k_sec + 1]) ++k_sec;
    const PathSection& sec = sections[k_sec];
    const Eigen::Matrix4d Xk = ptf::advance(sec_start[k_sec], ptf::curvature_pair(sec.curvature_per_m, sec.plane_rad), sk - sec_s0[k_sec]);
    pts.push_back(Xk.block<3, 1>(0, 3));
    s.push_back(sk);
  }
  if (total - s.back() > 1e-12) {
    pts.push_back(end);
    s.push_back(total);
  }
  return ReferencePath(std::move(pts), std::move(s), sample_m, kmax, start_pose);
}

ReferencePath ReferencePath::from_points(const std::vector<Eigen::Vector3d>& points_m, double sample_m) {
  check_sample(sample_m);
  std::vector<Eigen::Vector3d> in;
  for (std::size_t i = 0; i < points_m.size(); ++i) {
    if (!points_m[i].allFinite()) throw std::invalid_argument("path point " + std::to_string(i) + " is not finite");
    if (in.empty() || (points_m[i] - in.back()).norm() > 1e-12) in.push_back(points_m[i]);
  }
  if (in.size() < 2) throw std::invalid_argument("a path needs at least two distinct points");
  std::vector<Eigen::Vector3d> pts;
  std::vector<double> s;
  resample(in, sample_m, pts, s);
  if (pts.size() < 2) throw std::invalid_argument("path.sample_mm is longer than the path");
  // Discrete curvature: turning angle between consecutive chords over the mean chord length.
  double kmax = 0.0;
  for (std::size_t i = 1; i + 1 < pts.size(); ++i) {
    const Eigen::Vector3d a = pts[i] - pts[i - 1], b = pts[i + 1] - pts[i];
    const double ang = std::atan2(a.cross(b).norm(), a.dot(b));
    kmax = std::max(kmax, ang / (0.5 * (a.norm() + b.norm())));
  }
  const Eigen::Vector3d T = (pts[1] - pts[0]).normalized();
  Eigen::Vector3d N1 = Eigen::Vector3d::UnitX();
  if (std::abs(N1.dot(T)) > 0.99) N1 = Eigen::Vector3d::UnitY();
  return ReferencePath(std::move(pts), std::move(s), sample_m, kmax, ptf::make_pose(in.front(), T, N1));
}

ReferencePath ReferencePath::from_csv(const std::string& file, double sample_m) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file + ": cannot open the path CSV");
  std::string line;
  std::size_t line_no = 0;
  auto trim = [](const std::string& v) {
    const auto b = v.find_first_not_of(" \t\r");
    const auto e = v.find_last_not_of(" \t\r");
    return b == std::string::npos ? std::string() : v.substr(b, e - b + 1);
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (!trim(line).empty()) break;
  }
  if (trim(line) != "x_mm,y_mm,z_mm" && trim(line) != "x_mm, y_mm, z_mm")
    throw std::runtime_error(file + ":" + std::to_string(line_no) + ": the header must be x_mm,y_mm,z_mm (got '" + trim(line) + "')");
  static const char* const kColumns[] = {"x_mm", "y_mm", "z_mm"};
  std::vector<Eigen::Vector3d> pts;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    std::stringstream ss(line);
    std::string cell;
    Eigen::Vector3d p;
    int col = 0;
    while (std::getline(ss, cell, ',')) {
      if (col >= 3) throw std::runtime_error(file + ":" + std::to_string(line_no) + ": more than 3 columns");
      const std::string v = trim(cell);
      char* endp = nullptr;
      const double d = std::strtod(v.c_str(), &endp);
      if (v.empty() || endp != v.c_str() + v.size() || !std::isfinite(d))
        throw std::runtime_error(file + ":" + std::to_string(line_no) + ": column " + kColumns[col] + " is not a finite number (got '" + v +
                                 "')");
      p[col++] = units::mm_to_m(d);
    }
    if (col != 3) throw std::runtime_error(file + ":" + std::to_string(line_no) + ": expected 3 columns x_mm,y_mm,z_mm");
    pts.push_back(p);
  }
  try {
    return from_points(pts, sample_m);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(file + ": " + e.what());
  }
}

Eigen::Vector3d ReferencePath::at(double s_m) const {
  const double s = std::clamp(s_m, 0.0, length_m());
  const auto it = std::upper_bound(s_.begin(), s_.end(), s);
  if (it == s_.end()) return pts_.back();
  const std::size_t j = static_cast<std::size_t>(it - s_.begin()) - 1;
  const double t = (s - s_[j]) / (s_[j + 1] - s_[j]);
  return pts_[j] + t * (pts_[j + 1] - pts_[j]);
}

PathPoint ReferencePath::closest_point(const Eigen::Vector3d& q) const {
  // The chunk whose ball is nearest first: its answer prunes almost every other chunk.
  std::size_t first = 0;
  double first_lb = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < chunks_.size(); ++k) {
    const double lb = (chunks_[k].center - q).norm() - chunks_[k].radius_m;
    if (lb < first_lb) first_lb = lb, first = k;
  }
  return closest_point(q, first);
}

PathPoint ReferencePath::closest_point(const Eigen::Vector3d& q, std::size_t& hint) const {
  PathPoint best;
  double best_d2 = std::numeric_limits<double>::infinity(), best_d = best_d2;
  std::size_t best_chunk = hint < chunks_.size() ? hint : 0;
  // A ball (centre, radius) can hold a point nearer than the best only if |centre - q| < radius +
  // best distance: compared squared, no square root per ball.
  auto may_hold = [&](const Ball& b) {
    const double reach = b.radius_m + best_d;
    return (b.center - q).squaredNorm() < reach * reach;
  };
  auto scan = [&](std::size_t k) {
    for (const Ball& sub : chunks_[k].sub) {
      if (sub.first == sub.last || !may_hold(sub)) continue;
      const double before = best_d2;
      for (std::size_t i = sub.first; i < sub.last; ++i) {
        const Eigen::Vector3d a = pts_[i], ab = pts_[i + 1] - a;
        const double len2 = ab.squaredNorm();
        const double t = len2 > 0.0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
        const Eigen::Vector3d p = a + t * ab;
        const double d2 = (p - q).squaredNorm();
        if (d2 < best_d2) {
          best_d2 = d2;
          best.point = p;
          best.s_m = s_[i] + t * (s_[i + 1] - s_[i]);
          best_chunk = k;
        }
      }
      // The next sub-ball is pruned by this one's best (the first chunk's too).
      if (best_d2 != before) best_d = std::sqrt(best_d2);
    }
  };
  scan(best_chunk);
  const std::size_t first = best_chunk;
  for (std::size_t k = 0; k < chunks_.size(); ++k)
    if (k != first && may_hold(chunks_[k])) scan(k);
  hint = best_chunk;
  best.distance_m = best_d;
  return best;
}

namespace {
// Collects the crossings of one sphere in path order into a SphereIntersections.
struct CrossingRecorder {
  const std::vector<Eigen::Vector3d>& pts;
  const std::vector<double>& s;
  double r;
  SphereIntersections out;
  double last_s = -1.0;
  void operator()(std::size_t i, double t) {
    // Crossings closer than this along the path are one (a tangent touch whose discriminant
    // rounds positive, or a root at a shared vertex found from both sides).
    constexpr double kSameCrossing_m = 1e-9;
    const PathPoint p{pts[i] + t * (pts[i + 1] - pts[i]), s[i] + t * (s[i + 1] - s[i]), r};
    if (out.n > 0 && std::abs(p.s_m - last_s) < kSameCrossing_m) return;
    last_s = p.s_m;
    if (out.n == 0 || p.s_m > out.forward.s_m) out.forward = p;
    if (out.n == 0 || p.s_m < out.backward.s_m) out.backward = p;
    ++out.n;
  }
};
}  // namespace

template <class Record>
void ReferencePath::cross_segment(std::size_t i, double A, double B, double C, double r2, Record& record) const {
  if (A <= 0.0) return;
  // Most segments near a sphere have no root in [0, 1]; these three cases are left before the
  // square root and the divisions, without changing a recorded root:
  // - outside (C > 0) and moving away (B >= 0): both roots are negative, and so are their
  //   floating-point values below (qv < 0, C / qv < 0: the signs are exact);
  // - both ends inside, or outside with the far end still approaching (B <= -A), each by more
  //   than 1e-10 r^2: then the roots lie farther than about 1e-9 beyond [0, 1] (the slope of f
  //   over a segment is at most 2 |ab| (|ab| + |ac|), |ac| about r), and their rounding is
  //   1e-16. f(1) = A + 2B + C is the far end's |b - c|^2 - r^2 to a rounding of 1e-16 r^2.
  if (C > 0.0 && B >= 0.0) return;
  const double m = 1e-10 * r2, f1 = A + 2.0 * B + C;
  if ((C < -m && f1 < -m) || (C > m && f1 > m && B <= -A)) return;
  const double disc = B * B - A * C;
  if (disc < 0.0) return;
  const double sq = std::sqrt(disc);
  // Numerically stable roots of A t^2 + 2 B t + C = 0.
  const double qv = -(B + std::copysign(sq, B));
  double t1 = qv / A, t2 = qv != 0.0 ? C / qv : t1;
  if (t1 > t2) std::swap(t1, t2);
  const double t_hi = i == pts_.size() - 2 ? 1.0 : std::nextafter(1.0, 0.0);  // the last segment includes t = 1
  const bool in1 = t1 >= 0.0 && t1 <= t_hi, in2 = t2 >= 0.0 && t2 <= t_hi;
  if (in1) record(i, t1);
  if (in2 && (disc > 0.0 || !in1)) record(i, t2);
}

template <class Record>
void ReferencePath::cross_chunk(std::size_t k, double d_m, const Eigen::Vector3d& c, double r, Record& record) const {
  const Chunk& ch = chunks_[k];
  if (misses(d_m, ch.radius_m, r)) return;  // chunk wholly outside or inside
  for (const Ball& sub : ch.sub) {
    if (sub.first == sub.last || misses((sub.center - c).norm(), sub.radius_m, r)) continue;
    for (std::size_t i = sub.first; i < sub.last; ++i) {
      // |a + t (b - a) - c|^2 = r^2, t in [0, 1) (the last segment includes t = 1).
      const Eigen::Vector3d ab = pts_[i + 1] - pts_[i], ac = pts_[i] - c;
      cross_segment(i, ab.squaredNorm(), ac.dot(ab), ac.squaredNorm() - r * r, r * r, record);
    }
  }
}

SphereIntersections ReferencePath::intersect_sphere(const Eigen::Vector3d& c, double r) const {
  CrossingRecorder rec{pts_, s_, r, {}};
  for (std::size_t k = 0; k < chunks_.size(); ++k) cross_chunk(k, (chunks_[k].center - c).norm(), c, r, rec);
  return rec.out;
}

void SphereShell::reserve(std::size_t chunks, std::size_t samples) {
  chunk_.resize(chunks);
  d_m_.resize(chunks);
  chunk_stamp_.assign(chunks, 0);
  sub_stamp_.assign(chunks * kSubs, 0);
  sub_d_m_.resize(chunks * kSubs);
  const std::size_t segments = samples > 0 ? samples - 1 : 0;
  seg_A_.resize(segments);
  seg_B_.resize(segments);
  seg_C0_.resize(segments);
  generation_ = 0;
}

SphereIntersections ReferencePath::intersect_sphere(SphereShell& shell, double r) const {
  // cross_chunk's search, its radius-free terms taken from the shell (computed by the same
  // expressions the first time: the crossings are the full search's to the bit).
  static_assert(SphereShell::kSubs == static_cast<std::size_t>(kSubChunks), "the shell keeps one distance per sub-ball");
  CrossingRecorder rec{pts_, s_, r, {}};
  const Eigen::Vector3d& c = shell.c_;
  const std::uint32_t gen = shell.generation_;
  for (std::size_t j = 0; j < shell.n_; ++j) {
    const std::size_t k = shell.chunk_[j];
    const Chunk& ch = chunks_[k];
    if (misses(shell.d_m_[j], ch.radius_m, r)) continue;
    double* sub_d = &shell.sub_d_m_[k * SphereShell::kSubs];
    if (shell.chunk_stamp_[k] != gen) {
      for (std::size_t q = 0; q < SphereShell::kSubs; ++q) sub_d[q] = (ch.sub[q].center - c).norm();
      shell.chunk_stamp_[k] = gen;
    }
    for (std::size_t q = 0; q < SphereShell::kSubs; ++q) {
      const Ball& sub = ch.sub[q];
      if (sub.first == sub.last || misses(sub_d[q], sub.radius_m, r)) continue;
      std::uint32_t& stamp = shell.sub_stamp_[k * SphereShell::kSubs + q];
      if (stamp != gen) {
        for (std::size_t i = sub.first; i < sub.last; ++i) {
          const Eigen::Vector3d ab = pts_[i + 1] - pts_[i], ac = pts_[i] - c;
          shell.seg_A_[i] = ab.squaredNorm();
          shell.seg_B_[i] = ac.dot(ab);
          shell.seg_C0_[i] = ac.squaredNorm();
        }
        stamp = gen;
      }
      for (std::size_t i = sub.first; i < sub.last; ++i)
        cross_segment(i, shell.seg_A_[i], shell.seg_B_[i], shell.seg_C0_[i] - r * r, r * r, rec);
    }
  }
  return rec.out;
}

bool ReferencePath::begin_shell(const Eigen::Vector3d& c, double r_lo, double r_hi, SphereShell& shell) const {
  shell.n_ = 0;
  if (shell.chunk_.size() < chunks_.size() || shell.chunk_stamp_.size() < chunks_.size() || shell.seg_A_.size() + 1 < pts_.size())
    return false;
  shell.c_ = c;
  if (++shell.generation_ == 0) {  // the stamps wrapped (after 4e9 shells): none is valid
    std::fill(shell.chunk_stamp_.begin(), shell.chunk_stamp_.end(), 0);
    std::fill(shell.sub_stamp_.begin(), shell.sub_stamp_.end(), 0);
    shell.generation_ = 1;
  }
  for (std::size_t k = 0; k < chunks_.size(); ++k) {
    // Every radius in [r_lo, r_hi] misses the chunk when the whole range lies outside or inside
    // it. Far chunks are left out on the squared distance, with a margin that keeps every chunk
    // the test on the distance itself would keep; the square root only for the rest.
    const double rad = chunks_[k].radius_m, d2 = (chunks_[k].center - c).squaredNorm(), out = r_hi + rad;
    if (d2 > out * out * (1.0 + 1e-12)) continue;
    const double d = std::sqrt(d2);
    if (d - rad > r_hi || d + rad < r_lo) continue;
    shell.chunk_[shell.n_] = k;
    shell.d_m_[shell.n_] = d;
    ++shell.n_;
  }
  return true;
}

void ReferencePath::narrow_shell(double r_lo, double r_hi, SphereShell& shell) const {
  std::size_t n = 0;
  for (std::size_t j = 0; j < shell.n_; ++j) {
    const double d = shell.d_m_[j], rad = chunks_[shell.chunk_[j]].radius_m;
    if (d - rad > r_hi || d + rad < r_lo) continue;
    shell.chunk_[n] = shell.chunk_[j];
    shell.d_m_[n] = d;
    ++n;
  }
  shell.n_ = n;
}

PathPoint ReferencePath::closest_to_sphere(const Eigen::Vector3d& c, double r) const {
  PathPoint best;
  double best_gap = std::numeric_limits<double>::infinity();
  for (const Chunk& ch : chunks_) {
    const double d = (ch.center - c).norm();
    const double lo = std::max(0.0, d - ch.radius_m), hi = d + ch.radius_m;
    const double lb = r < lo ? lo - r : (r > hi ? r - hi : 0.0);
    if (lb >= best_gap) continue;
    for (std::size_t i = ch.first; i < ch.last; ++i) {
      // |x - c| is convex along the segment: below r, the farthest end is closest to the
      // sphere; above r, the nearest point; in between the segment crosses the sphere.
      const Eigen::Vector3d a = pts_[i], ab = pts_[i + 1] - a;
      const double len2 = ab.squaredNorm();
      const double t_near = len2 > 0.0 ? std::clamp((c - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
      const double q_near = (a + t_near * ab - c).norm();
      const double qa = (a - c).norm(), qb = (pts_[i + 1] - c).norm();
      double t = t_near, gap = 0.0;
      if (q_near > r) {
        gap = q_near - r;
      } else if (std::max(qa, qb) < r) {
        t = qa > qb ? 0.0 : 1.0;
        gap = r - std::max(qa, qb);
      } else {
        t = t_near;  // crossing: the sphere meets this segment (gap 0)
      }
      if (gap < best_gap) {
        best_gap = gap;
        best.point = a + t * ab;
        best.s_m = s_[i] + t * (s_[i + 1] - s_[i]);
        best.distance_m = (best.point - c).norm();
      }
    }
  }
  return best;
}

}  // namespace pbn
