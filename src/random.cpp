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
}  // namespace

// Built before main (static members): normal() reads them without a guard or a lock.
const std::array<double, kEdges> Rng::ziggurat_x = Ziggurat().x;
const std::array<double, kLayers> Rng::ziggurat_core = Ziggurat().core;

bool Rng::off_core(std::size_t i, double u, double& x) noexcept {
  const auto& X = ziggurat_x;
  if (i == 0) {  // the base: the tail beyond R
    x = normal_tail(u < 0.0);
    return true;
  }
  x = u * X[i];  // the wedge: accept under the curve
  const double x2 = x * x;
  const double f0 = std::exp(-0.5 * (X[i] * X[i] - x2)), f1 = std::exp(-0.5 * (X[i + 1] * X[i + 1] - x2));
  return f1 + uniform() * (f0 - f1) < 1.0;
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
