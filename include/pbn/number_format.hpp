#pragma once
// Numbers as text in pbn's output files (trajectory.csv, the JSON writer): printf's
// "%.<precision>g", written without a stream, a locale or a format string. For the precisions
// the files use (up to 9) it is 2.6 times faster than std::to_chars' exact digit search,
// which it falls back on where a rounding is close (issue 14).
//
//   std::string s;
//   append_general(s, 0.1234567890, 7);  // s == "0.1234568", as std::printf("%.7g") writes it
//   append_general(s, -2.5e-7, 6);       // appends "-2.5e-07"

#include <string>

namespace pbn {

/// Appends v exactly as std::printf("%.*g", precision, v) writes it in the "C" locale (std::to_chars'
/// general format, which the standard specifies so): precision significant digits (0 is taken as
/// 1), trailing zeros dropped, an exponent of at least two digits; "inf", "-inf", "nan" for the
/// non-finite values. Allocates only when out must grow.
void append_general(std::string& out, double v, int precision);

}  // namespace pbn
