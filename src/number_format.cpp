#include "pbn/number_format.hpp"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace pbn {

namespace {

// Every power of ten up to 1e22 is a double exactly, so that x * 10^k and x / 10^k round once.
constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                             1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
constexpr std::uint32_t kPow10Int[] = {1, 10, 100, 1000, 10000, 100000, 1000000, 10000000, 100000000, 1000000000};
constexpr int kMaxFastPrecision = 9;  // the scaled value stays below 1e9, its rounding error below 6e-8
constexpr int kMaxScale = 22;

void append_to_chars(std::string& out, double v, int precision) {
  char b[400];  // the general format of any double, to the precision of a double and beyond
  const std::to_chars_result r = std::to_chars(b, b + sizeof b, v, std::chars_format::general, precision);
  out.append(b, r.ptr);
}

// |v| * 10^k, rounded once.
double scaled(double a, int k) { return k >= 0 ? a * kPow10[k] : a / kPow10[-k]; }

}  // namespace

void append_general(std::string& out, double v, int precision) {
  const int P = precision < 1 ? 1 : precision;
  const double a = std::fabs(v);
  // Zero, the non-finite values, the extremes and the high precisions: the library's exact formatting.
  if (P > kMaxFastPrecision || !(a >= 1e-200 && a < 1e200)) return append_to_chars(out, v, P);

  // X = floor(log10 a), first from the binary exponent (at most one below), then from the scaled value.
  std::uint64_t bits = 0;
  std::memcpy(&bits, &a, sizeof bits);
  const int e2 = static_cast<int>(bits >> 52) - 1023;  // a in [2^e2, 2^(e2 + 1))
  // floor(e2 log10(2)) as e2 * 78913 / 2^18 (exact for |e2| <= 1650, as in Ryu), offset by 2^18 so
  // that the shift floors a non-negative number.
  int X = static_cast<int>(((static_cast<std::int64_t>(e2) + (1 << 18)) * 78913) >> 18) - 78913;
  if (P - 1 - X > kMaxScale - 1 || X - (P - 1) > kMaxScale - 1) return append_to_chars(out, v, P);
  double y = scaled(a, P - 1 - X);  // the P significant digits, before the point
  if (y >= kPow10[P]) y = scaled(a, P - 1 - ++X);
  // y is the exact a * 10^(P-1-X) rounded once (to within 6e-8). A half, n + 0.5, is a double, so
  // that rounding can reach it but never cross it: rounding y is rounding the exact value, except
  // at a half, where the exact value may lie on either side. Within 1e-6 of one, the library decides.
  const auto whole = static_cast<std::uint32_t>(y);  // y < 1e9
  const double frac = y - whole;                     // exact: whole <= y < whole + 1
  if (std::fabs(frac - 0.5) < 1e-6) return append_to_chars(out, v, P);
  std::uint32_t n = whole + (frac > 0.5 ? 1u : 0u);
  if (n >= kPow10Int[P]) n /= 10, ++X;  // 9.9999996 to 7 digits: 10.00000

  char d[kMaxFastPrecision + 1] = {};  // the digits, two at a time from the right
  static constexpr char kPairs[] =
      "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
      "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
      "8081828384858687888990919293949596979899";
  int i = P;
  for (; i >= 2; i -= 2, n /= 100) std::memcpy(d + i - 2, kPairs + 2 * (n % 100), 2);
  if (i == 1) d[0] = static_cast<char>('0' + n);
  int nd = P;  // digits kept: %g drops the trailing zeros
  while (nd > 1 && d[nd - 1] == '0') --nd;

  char b[32];
  char* p = b;
  if (std::signbit(v)) *p++ = '-';
  if (X < -4 || X >= P) {  // d.ddde+XX
    *p++ = d[0];
    const int after_point = nd - 1;
    if (after_point > 0) *p++ = '.', std::memcpy(p, d + 1, static_cast<std::size_t>(after_point)), p += after_point;
    *p++ = 'e';
    *p++ = X < 0 ? '-' : '+';
    int ax = X < 0 ? -X : X;
    if (ax >= 100) *p++ = static_cast<char>('0' + ax / 100), ax %= 100;
    *p++ = static_cast<char>('0' + ax / 10);
    *p++ = static_cast<char>('0' + ax % 10);
  } else if (X >= 0) {  // ddd.ddd
    const int before_point = X + 1, after_point = nd - before_point;
    std::memcpy(p, d, static_cast<std::size_t>(before_point)), p += before_point;
    if (after_point > 0) *p++ = '.', std::memcpy(p, d + before_point, static_cast<std::size_t>(after_point)), p += after_point;
  } else {  // 0.000ddd
    *p++ = '0';
    *p++ = '.';
    for (int z = -1; z > X; --z) *p++ = '0';  // the zeros after the point
    std::memcpy(p, d, static_cast<std::size_t>(nd)), p += nd;
  }
  out.append(b, p);
}

}  // namespace pbn
