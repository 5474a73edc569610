#pragma once
// The simulator's and the virtual bench's random numbers (FBG wavelength noise, dropped peaks,
// the plant's bias process, the references' scatter): one small generator and a fast normal
// method, both deterministic for a seed on every platform (std::normal_distribution is not
// specified, so its numbers differ between standard libraries).
//
//  - Rng: xoshiro256++ (Blackman and Vigna, "Scrambled linear pseudorandom number generators",
//    ACM TOMS 2021), 256 bits of state, period 2^256 - 1, seeded through splitmix64 as its
//    authors recommend. A UniformRandomBitGenerator, so <random>'s distributions accept it.
//  - Rng::normal(): the ziggurat of Marsaglia and Tsang (J. Stat. Softw. 5(8), 2000) with 128
//    layers, in Doornik's form (ZIGNOR, 2005): the layer and the abscissa from independent bits
//    of one 64-bit draw, exact (rejection with the density itself off the layers' cores, the
//    Marsaglia tail beyond R = 3.4426). About 99 % of draws cost one multiply and one compare.
//
// docs/simulator.md ("Random numbers") says why and what the change did to the seeded figures.
// Everything here is real-time safe: no allocation, no lock, no exception.

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

namespace pbn {

class Rng {
 public:
  using result_type = std::uint64_t;
  explicit Rng(std::uint64_t seed = 1) noexcept { this->seed(seed); }
  /// The state from seed through splitmix64 (never all zero).
  void seed(std::uint64_t seed) noexcept {
    for (auto& w : s_) w = splitmix64(seed);
  }
  static constexpr result_type min() noexcept { return 0; }
  static constexpr result_type max() noexcept { return std::numeric_limits<result_type>::max(); }
  /// The next 64 random bits (xoshiro256++).
  result_type operator()() noexcept {
    const std::uint64_t r = rotl(s_[0] + s_[3], 23) + s_[0];
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return r;
  }
  /// Uniform on [0, 1), 53 random bits.
  double uniform() noexcept { return static_cast<double>((*this)() >> 11) * 0x1.0p-53; }
  /// Standard normal (the ziggurat). The common draw, inside a layer's core, is inline; the
  /// wedges and the tail (about 1 %) go out of line.
  double normal() noexcept {
    for (double x = 0.0;;) {
      const std::uint64_t b = (*this)();
      const auto i = static_cast<std::size_t>(b & 0x7F);                // the layer: the low 7 bits
      const double u = static_cast<double>(b >> 11) * 0x1.0p-52 - 1.0;  // [-1, 1): the top 53 bits
      if (std::abs(u) < ziggurat_core[i]) return u * ziggurat_x[i];     // inside the layer's core
      if (off_core(i, u, x)) return x;
    }
  }
  /// Normal with mean mu and standard deviation sigma.
  double normal(double mu, double sigma) noexcept { return mu + sigma * normal(); }

  /// splitmix64 (Steele, Lea and Flood 2014): advances x and returns its next output.
  static std::uint64_t splitmix64(std::uint64_t& x) noexcept {
    std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  double normal_tail(bool negative) noexcept;
  /// A draw (layer i, abscissa u) outside its layer's core: true with x when the tail or the
  /// wedge accepts it; false for a new draw.
  [[nodiscard]] bool off_core(std::size_t i, double u, double& x) noexcept;
  // The ziggurat's tables (random.cpp): the layers' right edges and the parts of them wholly
  // under the curve. Filled before main; only read after.
  static const std::array<double, 129> ziggurat_x;
  static const std::array<double, 128> ziggurat_core;
  std::array<std::uint64_t, 4> s_{};
};

}  // namespace pbn
