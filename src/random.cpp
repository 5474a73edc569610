#include "pbn/random.hpp"

namespace pbn {
namespace {

// The ziggurat's 128 layers of equal area V under exp(-x^2 / 2), the base layer holding the
// tail beyond R (Marsaglia and Tsang 2000; the constants and the layout are Doornik's ZIGNOR).
constexpr int kLayers = 128;
constexpr std::size_t kEdges = 129;  // kLayers + 1 right edges
static_assert(kEdges == kLayers + 1, "one edge more than layers");
constexpr double kR = 3.442619855899;
constexpr double kV = 9.91256303526217e-3;

struct Ziggurat {
  std::array<double, kEdges> x{};      // right edges: x[0] = V / f(R) (the base's width), x[1] = R, x[128] = 0
  std::array<double, kLayers> core{};  // x[i + 1] / x[i]: the part of layer i wholly under the curve
  Ziggurat() noexcept {
    double f = std::exp(-0.5 * kR * kR);
    x[0] = kV / f;
    x[1] = kR;
    x[kLayers] = 0.0;
    for (int i = 2; i < kLayers; ++i) {
      x[i] = std::sqrt(-2.0 * std::log(kV / x[i - 1] + f));
      f = std::exp(-0.5 * x[i] * x[i]);
    }
    for (int i = 0; i < kLayers; ++i) core[i] = x[i + 1] / x[i];
  }
};
// Built before main (a namespace-scope constant): normal() reads it without a guard or a lock.
const Ziggurat kZig;

}  // namespace

double Rng::normal() noexcept {
  for (;;) {
    const std::uint64_t b = (*this)();
    const auto i = static_cast<std::size_t>(b & 0x7F);                // the layer: the low 7 bits
    const double u = static_cast<double>(b >> 11) * 0x1.0p-52 - 1.0;  // [-1, 1): the top 53 bits
    if (std::abs(u) < kZig.core[i]) return u * kZig.x[i];             // inside the layer's core
    if (i == 0) return normal_tail(u < 0.0);                          // the base: the tail beyond R
    const double x = u * kZig.x[i], x2 = x * x;                       // the wedge: accept under the curve
    const double f0 = std::exp(-0.5 * (kZig.x[i] * kZig.x[i] - x2)), f1 = std::exp(-0.5 * (kZig.x[i + 1] * kZig.x[i + 1] - x2));
    if (f1 + uniform() * (f0 - f1) < 1.0) return x;
  }
}

double Rng::normal_tail(bool negative) noexcept {
  // Marsaglia (1964): x = -ln(u1) / R, accepted when -2 ln(u2) >= x^2; u in (0, 1).
  auto open = [this] { return (static_cast<double>((*this)() >> 11) + 0.5) * 0x1.0p-53; };
  double x = 0.0, y = 0.0;
  do {
    x = std::log(open()) / kR;
    y = std::log(open());
  } while (-2.0 * y < x * x);
  return negative ? x - kR : kR - x;
}

}  // namespace pbn
