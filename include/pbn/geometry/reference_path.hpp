#pragma once
// Reference paths gamma_gt(s) for the guidance law (Section III.A, Table II): a polyline sampled
// by arc length, built from constant-curvature sections with the parallel transport frame or
// loaded from a CSV of points. Queries (closest point, sphere intersections) are exact on the
// polyline and never allocate; a two-level hierarchy of bounding balls over chunks of samples
// skips the chunks that cannot contain an answer.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace pbn {

/// One constant-curvature section of a path (Table II): length [m], curvature [1/m] and the
/// orientation of its bending plane [rad], measured from the parallel-transported N1 at the
/// start of the section (so 15 deg then 105 deg is a 90 deg discontinuity).
struct PathSection {
  double length_m = 0.0;
  double curvature_per_m = 0.0;
  double plane_rad = 0.0;
};

/// The point of a path closest to a query, with its arc length.
struct PathPoint {
  Eigen::Vector3d point = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  double s_m = std::numeric_limits<double>::quiet_NaN();         ///< arc length along the path
  double distance_m = std::numeric_limits<double>::quiet_NaN();  ///< |point - query|
};

/// Intersections of a sphere with the path (Algorithm 1, line 1): their number n and the ones
/// furthest forward and furthest back along the path.
struct SphereIntersections {
  int n = 0;
  PathPoint forward;   ///< the intersection with the largest arc length (valid if n >= 1)
  PathPoint backward;  ///< the intersection with the smallest arc length (valid if n >= 1)
};

/// The chunks of a path that a sphere about one centre can cross for some radius in [r_lo, r_hi],
/// with their distances from the centre, for a search over the radius (the saturation-aware
/// widening of Algorithm 1): each sphere then visits only these. What does not depend on the
/// radius is computed once per centre, the first time a sphere needs it: each sub-ball's distance
/// from the centre and, per segment ab with a = p_i, the terms |ab|^2, (a - c).ab and |a - c|^2 of
/// the crossing's quadratic. A sphere then costs a subtraction and a discriminant per segment.
/// reserve() allocates (configure); ReferencePath::begin_shell, narrow_shell and
/// intersect_sphere(shell, r) never do.
class SphereShell {
 public:
  /// Room for a path of `chunks` chunks (ReferencePath::chunk_count()) and `samples` samples (size()).
  void reserve(std::size_t chunks, std::size_t samples);
  std::size_t size() const { return n_; }

 private:
  friend class ReferencePath;
  static constexpr std::size_t kSubs = 4;  // = ReferencePath::kSubChunks
  Eigen::Vector3d c_ = Eigen::Vector3d::Zero();
  std::vector<std::size_t> chunk_;  // chunk indices, increasing
  std::vector<double> d_m_;         // |chunk centre - c|
  std::size_t n_ = 0;
  // The radius-free terms, valid where their stamp equals generation_ (begin_shell starts a new
  // generation instead of clearing them).
  std::uint32_t generation_ = 0;
  std::vector<std::uint32_t> chunk_stamp_, sub_stamp_;  // by chunk k; by sub-ball k * kSubs + q
  std::vector<double> sub_d_m_;                         // |sub-ball centre - c|, by k * kSubs + q
  std::vector<double> seg_A_, seg_B_, seg_C0_;          // by segment i: |ab|^2, (a - c).ab, |a - c|^2
};

class ReferencePath {
 public:
  static constexpr double kDefaultSampleM = 50e-6;  ///< 50 um, Section VI.B
  /// The most samples a path may hold (10 m at the default sample): a finer sample_mm is refused
  /// naming it, so that no configuration can make the path, and every search over it, unbounded.
  static constexpr std::size_t kMaxSamples = 200000;

  /// Builds the path from sections with the parallel transport frame (eq. 1-2) from start_pose
  /// (columns T, N1, N2, p). Throws std::invalid_argument naming the section and field.
  static ReferencePath from_sections(const std::vector<PathSection>& sections, const Eigen::Matrix4d& start_pose,
                                     double sample_m = kDefaultSampleM);
  /// Resamples a polyline by arc length. Throws std::invalid_argument naming the point.
  static ReferencePath from_points(const std::vector<Eigen::Vector3d>& points_m, double sample_m = kDefaultSampleM);
  /// Loads a CSV with the header x_mm,y_mm,z_mm (millimetres) and resamples it. Throws
  /// std::runtime_error naming the file, the line and the column.
  static ReferencePath from_csv(const std::string& file, double sample_m = kDefaultSampleM);

  double length_m() const { return s_.back(); }
  double sample_m() const { return sample_m_; }
  /// Largest curvature along the path [1/m]: exact for sections, the turning angle per sample
  /// for point data. The guidance law needs r < 1 / kappa_max (Section III.A).
  double kappa_max_per_m() const { return kappa_max_per_m_; }
  std::size_t size() const { return pts_.size(); }
  const Eigen::Vector3d& point(std::size_t i) const { return pts_[i]; }
  double arc_length(std::size_t i) const { return s_[i]; }
  const Eigen::Vector3d& start() const { return pts_.front(); }
  const Eigen::Vector3d& end() const { return pts_.back(); }
  /// The initial frame: the start pose for sections; for point data T along the first chord and
  /// N1 the world x axis made orthogonal to it (world y if x is parallel to T).
  const Eigen::Matrix4d& start_pose() const { return start_pose_; }
  /// The point at arc length s (clamped to [0, L]), linear between samples.
  Eigen::Vector3d at(double s_m) const;

  /// The path point nearest to q.
  PathPoint closest_point(const Eigen::Vector3d& q) const;
  /// The same point, the search started from chunk `hint` (in/out: the chunk the answer lies in,
  /// for the next call). A tip that moved little since the last call is found in its old chunk,
  /// which then prunes every other by a bound without a square root. Real-time safe.
  PathPoint closest_point(const Eigen::Vector3d& q, std::size_t& hint) const;
  /// All crossings of the sphere |x - c| = r with the polyline; each vertex counts once and a
  /// tangent touch counts once.
  SphereIntersections intersect_sphere(const Eigen::Vector3d& c, double r_m) const;
  /// The same crossings of a sphere of radius r_m about the shell's centre, visiting only the
  /// shell's chunks: equal, to the bit, to intersect_sphere(c, r_m) for r_m in the shell's range.
  /// Fills the shell's radius-free terms where this sphere first needs them.
  SphereIntersections intersect_sphere(SphereShell& shell, double r_m) const;
  /// The shell of the spheres about c with radii in [r_lo_m, r_hi_m]; false (and the shell
  /// unusable) when its capacity (SphereShell::reserve(chunk_count(), size())) is too small.
  bool begin_shell(const Eigen::Vector3d& c, double r_lo_m, double r_hi_m, SphereShell& shell) const;
  /// Keeps the chunks that radii in [r_lo_m, r_hi_m] can still cross (a subrange of the shell's).
  void narrow_shell(double r_lo_m, double r_hi_m, SphereShell& shell) const;
  std::size_t chunk_count() const { return chunks_.size(); }
  /// The path point that minimises | |gamma - c| - r |: "the reference path point closest to the
  /// sphere" of Algorithm 1, line 11.
  PathPoint closest_to_sphere(const Eigen::Vector3d& c, double r_m) const;

 private:
  static constexpr int kSubChunks = 4;
  struct Ball {
    Eigen::Vector3d center;
    double radius_m;
    std::size_t first, last;  // sample indices; segments first..last-1
  };
  struct Chunk : Ball {
    Ball sub[kSubChunks];  // the chunk's segments in kSubChunks runs (empty: first == last)
  };
  /// The crossings of the sphere (c, r) with the segments of chunk k, whose centre is d_m from c.
  template <class Record>
  void cross_chunk(std::size_t k, double d_m, const Eigen::Vector3d& c, double r, Record& record) const;
  /// The crossings of segment i with a sphere of radius^2 r2, from the terms of its quadratic
  /// A t^2 + 2 B t + C = 0 (A = |ab|^2 > 0, B = (a - c).ab, C = |a - c|^2 - r^2).
  template <class Record>
  void cross_segment(std::size_t i, double A, double B, double C, double r2, Record& record) const;
  ReferencePath(std::vector<Eigen::Vector3d> pts, std::vector<double> s, double sample_m, double kappa_max,
                const Eigen::Matrix4d& start_pose);
  void build_chunks();

  std::vector<Eigen::Vector3d> pts_;
  std::vector<double> s_;
  std::vector<Chunk> chunks_;
  double sample_m_ = kDefaultSampleM;
  double kappa_max_per_m_ = 0.0;
  Eigen::Matrix4d start_pose_ = Eigen::Matrix4d::Identity();
};

}  // namespace pbn
