#include "pbn/needle/permissibility.hpp"

#include <algorithm>

namespace pbn {

const char* to_string(Permissibility p) noexcept {
  switch (p) {
    case Permissibility::kOk: return "ok";
    case Permissibility::kOffsetRange: return "P1: relative offset beyond o_max";
    case Permissibility::kDiagonalPair: return "P2: a diagonal pair ahead of the other pair driven forward";
    case Permissibility::kTipMoved: return "P3: the leading tip moved during tip programming";
  }
  return "unknown";
}

PermissibilityCheck check_permissibility(const PbnModel& model, const Offsets& s, const Offsets& v, double tol, double vtol) noexcept {
  PermissibilityCheck out;
  if (s.maxCoeff() - s.minCoeff() > model.config().o_max_m + tol) {  // P1
    Eigen::Index i = 0;
    s.minCoeff(&i);
    out.verdict = Permissibility::kOffsetRange;
    out.segment = static_cast<int>(i);
    return out;
  }
  for (int a = 0; a < kSegments; ++a) {  // P2, each pair once
    const int c = model.diagonal(a);
    if (c < a) continue;
    double other_max = -1e300, other_vmax = -1e300;
    for (int j = 0; j < kSegments; ++j)
      if (j != a && j != c) other_max = std::max(other_max, s(j)), other_vmax = std::max(other_vmax, v(j));
    if (std::min(s(a), s(c)) <= other_max + tol) continue;
    for (const int k : {a, c}) {
      if (v(k) > other_vmax + std::max(vtol, 1e-12)) {
        out.verdict = Permissibility::kDiagonalPair;
        out.segment = k;
        return out;
      }
    }
  }
  return out;
}

}  // namespace pbn
