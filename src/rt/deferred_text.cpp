#include "pbn/rt/deferred_text.hpp"

#include <cstddef>
#include <cstdio>
#include <cstring>
#include <string_view>

namespace pbn::rt {
namespace {

// One conversion at fmt[0] == '%': its length modifier and conversion character, and its end.
struct Spec {
  const char* end = nullptr;  ///< one past the conversion character
  char length[3] = {};        ///< "", "h", "hh", "l", "ll", "z", "j", "t"
  char conv = 0;              ///< 0: unsupported
  bool star = false;
};

Spec parse_spec(const char* f) noexcept {
  Spec s;
  const char* p = f + 1;
  while (*p != '\0' && std::strchr("-+ #0'", *p) != nullptr) ++p;
  while (*p == '*' || (*p >= '0' && *p <= '9')) s.star |= *p++ == '*';
  if (*p == '.') {
    ++p;
    while (*p == '*' || (*p >= '0' && *p <= '9')) s.star |= *p++ == '*';
  }
  int k = 0;
  while (*p != '\0' && std::strchr("hlzjtL", *p) != nullptr && k < 2) s.length[k++] = *p++;
  if (*p == '\0') {
    s.end = p;
    return s;
  }
  s.conv = *p;
  s.end = p + 1;
  if (s.star || std::strchr("diouxXfFeEgGaAcsp%", s.conv) == nullptr || std::strcmp(s.length, "L") == 0) s.conv = 0;
  return s;
}

// snprintf of one conversion spec with its one value, appended to out (two passes: any length).
template <typename T>
void emit(std::string& out, const std::string& spec, T value) {
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
  const int need = std::snprintf(nullptr, 0, spec.c_str(), value);
  if (need <= 0) return;
  const std::size_t at = out.size();
  out.resize(at + static_cast<std::size_t>(need) + 1);
  std::snprintf(&out[at], static_cast<std::size_t>(need) + 1, spec.c_str(), value);
#pragma GCC diagnostic pop
  out.resize(at + static_cast<std::size_t>(need));
}

}  // namespace

void DeferredText::set(const char* fmt, ...) noexcept {
  va_list ap;
  va_start(ap, fmt);
  vset(fmt, ap);
  va_end(ap);
}

void DeferredText::vset_prefixed(const char* prefix_fmt, long long prefix_arg, const char* fmt, va_list ap) noexcept {
  vset(fmt, ap);
  prefix_fmt_ = prefix_fmt;
  prefix_arg_ = prefix_arg;
}

void DeferredText::vset(const char* fmt, va_list ap) noexcept {
  clear();
  fmt_ = fmt;
  for (const char* f = fmt; f != nullptr && *f != '\0'; ++f) {
    if (*f != '%') continue;
    const Spec s = parse_spec(f);
    f = s.end - 1;
    if (s.conv == '%') continue;
    if (s.conv == 0 || n_ >= kMaxArgs) {
      truncated_ = true;
      return;
    }
    Arg& a = args_[n_++];
    const std::string_view len(s.length);
    switch (s.conv) {
      case 'd':
      case 'i':
        if (len == "ll" || len == "j")
          a.type = Type::kLongLong, a.i = va_arg(ap, long long);
        else if (len == "l" || len == "t")
          a.type = Type::kLong, a.i = va_arg(ap, long);
        else if (len == "z")
          a.type = Type::kSize, a.i = static_cast<long long>(va_arg(ap, std::ptrdiff_t));
        else
          a.type = Type::kInt, a.i = va_arg(ap, int);  // h, hh: promoted to int
        break;
      case 'o':
      case 'u':
      case 'x':
      case 'X':
        if (len == "ll" || len == "j")
          a.type = Type::kUlongLong, a.u = va_arg(ap, unsigned long long);
        else if (len == "l" || len == "t")
          a.type = Type::kUlong, a.u = va_arg(ap, unsigned long);
        else if (len == "z")
          a.type = Type::kUsize, a.u = va_arg(ap, std::size_t);
        else
          a.type = Type::kUint, a.u = va_arg(ap, unsigned int);
        break;
      case 'c': a.type = Type::kChar, a.i = va_arg(ap, int); break;
      case 's': a.type = Type::kString, a.s = va_arg(ap, const char*); break;
      case 'p': a.type = Type::kPointer, a.p = va_arg(ap, const void*); break;
      default: a.type = Type::kDouble, a.d = va_arg(ap, double); break;  // f F e E g G a A
    }
  }
}

void DeferredText::append(std::string& out, const char* fmt, const Arg* args, int n, bool truncated) {
  int k = 0;
  for (const char* f = fmt; *f != '\0';) {
    if (*f != '%') {
      out += *f++;
      continue;
    }
    const Spec s = parse_spec(f);
    const std::string spec(f, static_cast<std::size_t>(s.end - f));
    f = s.end;
    if (s.conv == '%') {
      out += '%';
      continue;
    }
    if (s.conv == 0 || k >= n) {
      if (truncated) out += "[...]";
      return;
    }
    const Arg& a = args[k++];
    switch (a.type) {  // the value goes back with the exact type its conversion reads
      case Type::kInt: emit(out, spec, static_cast<int>(a.i)); break;
      case Type::kLong: emit(out, spec, static_cast<long>(a.i)); break;
      case Type::kLongLong: emit(out, spec, a.i); break;
      case Type::kSize: emit(out, spec, static_cast<std::ptrdiff_t>(a.i)); break;
      case Type::kUint: emit(out, spec, static_cast<unsigned int>(a.u)); break;
      case Type::kUlong: emit(out, spec, static_cast<unsigned long>(a.u)); break;
      case Type::kUlongLong: emit(out, spec, a.u); break;
      case Type::kUsize: emit(out, spec, static_cast<std::size_t>(a.u)); break;
      case Type::kDouble: emit(out, spec, a.d); break;
      case Type::kChar: emit(out, spec, static_cast<int>(a.i)); break;
      case Type::kPointer: emit(out, spec, a.p); break;
      case Type::kString: emit(out, spec, a.s != nullptr ? a.s : "(null)"); break;
    }
  }
}

std::string DeferredText::str() const {
  std::string out;
  if (fmt_ == nullptr) return out;
  if (prefix_fmt_ != nullptr) {
    Arg p{};
    p.type = Type::kInt;  // the prefix's one conversion reads an int (e.g. "node %d: ")
    p.i = prefix_arg_;
    append(out, prefix_fmt_, &p, 1, false);
  }
  append(out, fmt_, args_, n_, truncated_);
  return out;
}

}  // namespace pbn::rt
