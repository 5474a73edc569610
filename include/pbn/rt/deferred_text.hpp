#pragma once
// A printf-style message recorded on the real-time path without formatting it. The real-time
// side keeps the format (a string literal) and the argument values (at most kMaxArgs); str()
// formats them later, on a thread that may allocate. Recording parses the conversions only to
// fetch each argument with its type: no text is produced, nothing is allocated, nothing throws.
// A %s argument is kept as a pointer: it must outlive the record (a literal, an enum's name, a
// configuration string). Not supported: '*' widths, %n, long double; they end the record
// ("[...]" in str()).

#include <cstdarg>
#include <cstdint>
#include <string>

namespace pbn::rt {

class DeferredText {
 public:
  static constexpr int kMaxArgs = 12;

  void clear() noexcept {
    fmt_ = prefix_fmt_ = nullptr;
    n_ = 0;
    truncated_ = false;
  }
  [[nodiscard]] bool empty() const noexcept { return fmt_ == nullptr; }
  const char* format() const noexcept { return fmt_; }

  void set(const char* fmt, ...) noexcept __attribute__((format(printf, 2, 3)));
  void vset(const char* fmt, va_list ap) noexcept;
  /// The same, after a prefix with one integer argument (e.g. "node %d: ").
  void vset_prefixed(const char* prefix_fmt, long long prefix_arg, const char* fmt, va_list ap) noexcept;

  /// The formatted message ("" when empty). Allocates: not for the real-time path.
  std::string str() const;

 private:
  enum class Type : std::uint8_t { kInt, kLong, kLongLong, kSize, kUint, kUlong, kUlongLong, kUsize, kDouble, kChar, kString, kPointer };
  struct Arg {
    Type type;
    union {
      long long i;
      unsigned long long u;
      double d;
      const char* s;
      const void* p;
    };
  };
  static void append(std::string& out, const char* fmt, const Arg* args, int n, bool truncated);

  const char* fmt_ = nullptr;
  const char* prefix_fmt_ = nullptr;
  long long prefix_arg_ = 0;
  Arg args_[kMaxArgs]{};
  int n_ = 0;
  bool truncated_ = false;
};

}  // namespace pbn::rt
