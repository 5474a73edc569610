#include "pbn/interrogator/stream_protocols.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "pbn/rt/byte_order.hpp"

namespace pbn::interrogator {

const char* to_string(Protocol p) noexcept {
  switch (p) {
    case Protocol::kPbn: return "pbn";
    case Protocol::kHyperion: return "hyperion";
    case Protocol::kIllumisense: return "illumisense";
  }
  return "?";
}

bool parse_protocol(const std::string& name, Protocol& out) noexcept {
  for (Protocol p : {Protocol::kPbn, Protocol::kHyperion, Protocol::kIllumisense})
    if (name == to_string(p)) {
      out = p;
      return true;
    }
  return false;
}

int default_port(Protocol p) noexcept {
  switch (p) {
    case Protocol::kPbn: return 47010;
    case Protocol::kHyperion: return 51972;
    case Protocol::kIllumisense: return 2055;
  }
  return 0;
}

const char* to_string(RecordError e) noexcept {
  switch (e) {
    case RecordError::kOk: return "ok";
    case RecordError::kInstrumentError: return "instrument error status";
    case RecordError::kBadHeader: return "bad header";
    case RecordError::kBadChannelCount: return "bad channel count";
    case RecordError::kBadPeakCount: return "bad peak count";
    case RecordError::kLengthMismatch: return "length does not match the counts";
    case RecordError::kBadField: return "a field is not a number";
    case RecordError::kBadTime: return "date or time out of range";
    case RecordError::kCount: break;
  }
  return "?";
}

std::int64_t days_from_civil(std::int64_t y, unsigned m, unsigned d) noexcept {
  y -= m <= 2 ? 1 : 0;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const auto yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m > 2 ? m - 3 : m + 9) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}

namespace {

// The inverse of days_from_civil (Hinnant's civil_from_days).
void civil_from_days(std::int64_t z, std::int64_t& y, unsigned& m, unsigned& d) noexcept {
  z += 719468;
  const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const auto doe = static_cast<unsigned>(z - era * 146097);
  const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const unsigned mp = (5 * doy + 2) / 153;
  d = doy - (153 * mp + 2) / 5 + 1;
  m = mp < 10 ? mp + 3 : mp - 9;
  y = static_cast<std::int64_t>(yoe) + era * 400 + (m <= 2 ? 1 : 0);
}

std::uint32_t get_u32_be(const std::uint8_t* p) noexcept {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]};
}

// ---- Hyperion ----
RecordError decode_hyperion(const std::uint8_t* b, std::size_t n, std::uint8_t status, const DatagramLimits& lim, InterrogatorSample& out,
                            PeakDrops& drops) noexcept {
  if (status != 0) return RecordError::kInstrumentError;
  if (n < kHyperionPeaksHeaderBytes + 2) return RecordError::kLengthMismatch;
  const std::size_t h = rt::get_u16(b);
  if (h < kHyperionPeaksHeaderBytes + 2 || (h - kHyperionPeaksHeaderBytes) % 2 != 0) return RecordError::kBadHeader;
  if (h > n) return RecordError::kLengthMismatch;
  const int channels = static_cast<int>((h - kHyperionPeaksHeaderBytes) / 2);
  if (channels > kMaxChannels || (lim.channels > 0 && channels != lim.channels)) return RecordError::kBadChannelCount;
  const std::uint64_t serial = rt::get_u64(b + 8);
  const std::uint32_t sec = rt::get_u32(b + 16), ns = rt::get_u32(b + 20);
  if (ns >= 1000000000u) return RecordError::kBadHeader;
  std::size_t total = 0;
  for (int c = 0; c < channels; ++c) {
    const auto k = static_cast<std::int16_t>(rt::get_u16(b + kHyperionPeaksHeaderBytes + 2 * static_cast<std::size_t>(c)));
    if (k < 0 || k > kMaxPeaksPerChannel) return RecordError::kBadPeakCount;
    total += static_cast<std::size_t>(k);
  }
  if (n - h != 8 * total) return RecordError::kLengthMismatch;
  out.clear();
  out.channels = channels;
  out.sequence = serial;
  out.timestamp_ns = static_cast<std::int64_t>(sec) * 1000000000 + static_cast<std::int64_t>(ns);
  const std::uint8_t* w = b + h;
  for (int c = 0; c < channels; ++c) {
    const int k = static_cast<std::int16_t>(rt::get_u16(b + kHyperionPeaksHeaderBytes + 2 * static_cast<std::size_t>(c)));
    for (int i = 0; i < k; ++i, w += 8) (void)keep_peak(out, c, rt::get_f64(w), lim, drops);
  }
  return RecordError::kOk;
}

std::size_t encode_hyperion(const InterrogatorSample& s, std::uint8_t* buf, std::size_t cap) noexcept {
  std::size_t total = 0;
  for (int c = 0; c < s.channels; ++c) total += static_cast<std::size_t>(s.peak_count[static_cast<std::size_t>(c)]);
  const std::size_t h = kHyperionPeaksHeaderBytes + 2 * static_cast<std::size_t>(s.channels), content = h + 8 * total;
  const std::size_t n = kHyperionReadHeaderBytes + content;
  if (n > cap || s.channels < 1 || s.channels > kMaxChannels) return 0;
  buf[0] = 0, buf[1] = 0;   // status: success; response type
  rt::put_u16(buf + 2, 0);  // no message text
  rt::put_u32(buf + 4, static_cast<std::uint32_t>(content));
  std::uint8_t* b = buf + kHyperionReadHeaderBytes;
  rt::put_u16(b, static_cast<std::uint16_t>(h));
  rt::put_u16(b + 2, 1);  // version
  rt::put_u32(b + 4, 0);  // reserved
  rt::put_u64(b + 8, s.sequence);
  const std::int64_t t = s.timestamp_ns < 0 ? 0 : s.timestamp_ns;
  rt::put_u32(b + 16, static_cast<std::uint32_t>(t / 1000000000));
  rt::put_u32(b + 20, static_cast<std::uint32_t>(t % 1000000000));
  for (int c = 0; c < s.channels; ++c)
    rt::put_u16(b + kHyperionPeaksHeaderBytes + 2 * static_cast<std::size_t>(c),
                static_cast<std::uint16_t>(s.peak_count[static_cast<std::size_t>(c)]));
  std::uint8_t* w = b + h;
  for (int c = 0; c < s.channels; ++c)
    for (int k = 0; k < s.peak_count[static_cast<std::size_t>(c)]; ++k, w += 8)
      rt::put_f64(w, s.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)]);
  return n;
}

// ---- ILLumiSense ----
// Tab-separated fields of one record; next() gives the next one (false at the end).
class Fields {
 public:
  Fields(const char* p, std::size_t n) noexcept : p_(p), end_(p + n) {
    while (end_ > p_ && (end_[-1] == '\r' || end_[-1] == '\n')) --end_;  // a trailing line end
  }
  bool next(const char*& b, const char*& e) noexcept {
    if (done_) return false;
    b = p_;
    e = static_cast<const char*>(std::memchr(p_, '\t', static_cast<std::size_t>(end_ - p_)));
    if (e == nullptr) e = end_, done_ = true;
    p_ = e + (done_ ? 0 : 1);
    return true;
  }
  bool at_end() const noexcept { return done_; }

 private:
  const char* p_;
  const char* end_;
  bool done_ = false;
};

template <typename T>
bool whole(const char* b, const char* e, T& v) noexcept {
  if (b == e) return false;
  const auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

bool number(const char* b, const char* e, double& v) noexcept {
  if (b == e) return false;
  const auto r = std::from_chars(b, e, v, std::chars_format::general);
  return r.ec == std::errc() && r.ptr == e;
}

// "YYYY-MM-DD" and "HH:MM:SS[.f...]" (UTC) -> ns since 1970.
RecordError parse_time(const char* db, const char* de, const char* tb, const char* te, std::int64_t& ns) noexcept {
  int y = 0;
  unsigned mo = 0, d = 0, hh = 0, mm = 0, ss = 0;
  if (de - db != 10 || db[4] != '-' || db[7] != '-' || !whole(db, db + 4, y) || !whole(db + 5, db + 7, mo) || !whole(db + 8, db + 10, d))
    return RecordError::kBadTime;
  if (te - tb < 8 || tb[2] != ':' || tb[5] != ':' || !whole(tb, tb + 2, hh) || !whole(tb + 3, tb + 5, mm) || !whole(tb + 6, tb + 8, ss))
    return RecordError::kBadTime;
  std::int64_t frac_ns = 0;
  if (te - tb > 8) {
    if (tb[8] != '.' || te - tb > 18) return RecordError::kBadTime;
    std::int64_t scale = 100000000;
    for (const char* c = tb + 9; c < te; ++c, scale /= 10) {
      if (*c < '0' || *c > '9') return RecordError::kBadTime;
      frac_ns += (*c - '0') * scale;
    }
    if (te == tb + 9) return RecordError::kBadTime;  // a point without digits
  }
  if (y < 1970 || y > 2200 || mo < 1 || mo > 12 || d < 1 || d > 31 || hh > 23 || mm > 59 || ss > 60) return RecordError::kBadTime;
  ns = ((days_from_civil(y, mo, d) * 24 + hh) * 60 + mm) * 60 + ss;
  ns = ns * 1000000000 + frac_ns;
  return RecordError::kOk;
}

RecordError decode_illumisense(const char* text, std::size_t n, const DatagramLimits& lim, InterrogatorSample& out,
                               PeakDrops& drops) noexcept {
  Fields f(text, n);
  const char *db, *de, *tb, *te, *b, *e;
  if (!f.next(db, de) || !f.next(tb, te)) return RecordError::kBadField;
  std::int64_t ns = 0;
  if (const RecordError t = parse_time(db, de, tb, te, ns); t != RecordError::kOk) return t;
  std::uint64_t number_of_sample = 0;
  int channels = 0;
  if (!f.next(b, e) || !whole(b, e, number_of_sample)) return RecordError::kBadField;
  if (!f.next(b, e) || !whole(b, e, channels)) return RecordError::kBadField;
  if (channels < 1 || channels > kMaxChannels || (lim.channels > 0 && channels != lim.channels)) return RecordError::kBadChannelCount;
  out.clear();
  out.channels = channels;
  out.sequence = number_of_sample;
  out.timestamp_ns = ns;
  for (int c = 0; c < channels; ++c) {
    int number_of_channel = 0, k = 0;
    unsigned status = 0;
    if (!f.next(b, e) || !whole(b, e, number_of_channel) || number_of_channel != c + 1) return RecordError::kBadField;
    if (!f.next(b, e) || !whole(b, e, k)) return RecordError::kBadField;
    if (k < 0 || k > kMaxPeaksPerChannel) return RecordError::kBadPeakCount;
    if (!f.next(b, e) || !whole(b, e, status) || status > 0xFFFF) return RecordError::kBadField;
    if (status != 0) ++drops.channel_status;
    for (int i = 0; i < k; ++i) {
      double nm = 0.0;
      if (!f.next(b, e)) return RecordError::kLengthMismatch;
      // A field that is not a number at all is a broken record; "nan" or "inf" is one bad peak.
      if (!number(b, e, nm)) return RecordError::kBadField;
      if (status == 0) (void)keep_peak(out, c, nm, lim, drops);
    }
    for (int i = 0; i < k; ++i) {  // the powers [dBm], checked as numbers, not used
      double dbm = 0.0;
      if (!f.next(b, e)) return RecordError::kLengthMismatch;
      if (!number(b, e, dbm)) return RecordError::kBadField;
    }
  }
  if (!f.at_end()) return RecordError::kLengthMismatch;  // fields beyond the last channel
  return RecordError::kOk;
}

std::size_t encode_illumisense(const InterrogatorSample& s, const std::array<std::uint16_t, kMaxChannels>* status, std::uint8_t* buf,
                               std::size_t cap) noexcept {
  if (cap < kIllumisensePrefixBytes + 64 || s.channels < 1 || s.channels > kMaxChannels) return 0;
  char* const text = reinterpret_cast<char*>(buf + kIllumisensePrefixBytes);
  const std::size_t room = std::min(cap, kMaxRecordBytes) - kIllumisensePrefixBytes;
  std::size_t at = 0;
  bool ok = true;
  // Each field is written with a literal format; took() advances past it, or marks the record too long.
  auto took = [&](int w) {
    if (!ok || w < 0 || static_cast<std::size_t>(w) >= room - at)
      ok = false;
    else
      at += static_cast<std::size_t>(w);
  };
  const std::int64_t t = s.timestamp_ns < 0 ? 0 : s.timestamp_ns;
  const std::int64_t sec = t / 1000000000, days = sec / 86400, tod = sec % 86400;
  std::int64_t y = 0;
  unsigned m = 0, d = 0;
  civil_from_days(days, y, m, d);
  took(std::snprintf(text + at, room - at, "%04lld-%02u-%02u\t%02lld:%02lld:%02lld.%09lld\t%llu\t%d", static_cast<long long>(y), m, d,
                     static_cast<long long>(tod / 3600), static_cast<long long>(tod / 60 % 60), static_cast<long long>(tod % 60),
                     static_cast<long long>(t % 1000000000), static_cast<unsigned long long>(s.sequence), s.channels));
  for (int c = 0; ok && c < s.channels; ++c) {
    const auto ck = static_cast<std::size_t>(c);
    took(std::snprintf(text + at, room - at, "\t%d\t%d\t%u", c + 1, s.peak_count[ck], status != nullptr ? unsigned{(*status)[ck]} : 0u));
    for (int k = 0; ok && k < s.peak_count[ck]; ++k)
      took(std::snprintf(text + at, room - at, "\t%.6f", s.peaks_nm[ck][static_cast<std::size_t>(k)]));
    for (int k = 0; ok && k < s.peak_count[ck]; ++k) took(std::snprintf(text + at, room - at, "\t%.2f", -20.0));
  }
  if (ok) took(std::snprintf(text + at, room - at, "\r\n"));
  if (!ok) return 0;
  for (int i = 0; i < 4; ++i) buf[i] = static_cast<std::uint8_t>(at >> (8 * (3 - i)));  // big-endian length
  return kIllumisensePrefixBytes + at;
}

}  // namespace

bool keep_peak(InterrogatorSample& s, int c, double nm, const DatagramLimits& lim, PeakDrops& drops) noexcept {
  const int n = s.peak_count[static_cast<std::size_t>(c)];
  if (!std::isfinite(nm)) return ++drops.non_finite, false;
  if (nm < lim.min_nm || nm > lim.max_nm) return ++drops.out_of_band, false;
  if (n > 0 && nm <= s.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(n - 1)]) return ++drops.not_ascending, false;
  if (!s.add_peak(c, nm)) return ++drops.overflow, false;
  return true;
}

Frame next_frame(Protocol p, const std::uint8_t* buf, std::size_t n) noexcept {
  Frame f;
  if (p == Protocol::kHyperion) {
    if (n < kHyperionReadHeaderBytes) return f;
    const std::size_t message = rt::get_u16(buf + 2), content = rt::get_u32(buf + 4);
    if (message + content > kMaxRecordBytes) return f.status = Frame::kLost, f;
    f.total = kHyperionReadHeaderBytes + message + content;
    if (n < f.total) return f;
    f.status = Frame::kRecord;
    f.instrument_status = buf[0];
    f.body = kHyperionReadHeaderBytes + message;  // the message text (empty on the stream) is skipped
    f.body_bytes = content;
    return f;
  }
  if (p == Protocol::kIllumisense) {
    if (n < kIllumisensePrefixBytes) return f;
    const std::size_t len = get_u32_be(buf);
    if (len == 0 || len > kMaxRecordBytes) return f.status = Frame::kLost, f;
    f.total = kIllumisensePrefixBytes + len;
    if (n < f.total) return f;
    f.status = Frame::kRecord;
    f.body = kIllumisensePrefixBytes;
    f.body_bytes = len;
    return f;
  }
  f.status = Frame::kLost;  // kPbn: datagrams, not a stream
  return f;
}

RecordError decode_record(Protocol p, const std::uint8_t* body, std::size_t n, std::uint8_t status, const DatagramLimits& lim,
                          InterrogatorSample& out, PeakDrops& drops) noexcept {
  if (body == nullptr) return RecordError::kLengthMismatch;
  if (p == Protocol::kHyperion) return decode_hyperion(body, n, status, lim, out, drops);
  if (p == Protocol::kIllumisense) return decode_illumisense(reinterpret_cast<const char*>(body), n, lim, out, drops);
  return RecordError::kBadHeader;
}

std::size_t encode_record(Protocol p, const InterrogatorSample& s, const std::array<std::uint16_t, kMaxChannels>* status, std::uint8_t* buf,
                          std::size_t cap) noexcept {
  if (p == Protocol::kHyperion) return encode_hyperion(s, buf, cap);
  if (p == Protocol::kIllumisense) return encode_illumisense(s, status, buf, cap);
  return 0;
}

}  // namespace pbn::interrogator
