#include "pbn/interrogator/datagram.hpp"

#include <array>
#include <cmath>

#include "pbn/rt/byte_order.hpp"

namespace pbn::interrogator {
namespace {
constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();
}  // namespace

std::uint32_t crc32(const std::uint8_t* data, std::size_t n) noexcept {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = kCrcTable[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

const char* to_string(DatagramError e) noexcept {
  switch (e) {
    case DatagramError::kOk: return "ok";
    case DatagramError::kTooShort: return "too short";
    case DatagramError::kTooLong: return "longer than 1400 bytes";
    case DatagramError::kBadMagic: return "bad magic";
    case DatagramError::kBadVersion: return "unsupported version";
    case DatagramError::kBadHeaderLength: return "bad header length";
    case DatagramError::kBadChannelCount: return "bad channel count";
    case DatagramError::kTooManyPeaks: return "too many peaks in a channel";
    case DatagramError::kLengthMismatch: return "length does not match the counts";
    case DatagramError::kBadCrc: return "CRC mismatch";
    case DatagramError::kUnknownFlags: return "unknown flag bits";
    case DatagramError::kInterrogatorError: return "interrogator reports an error";
    case DatagramError::kChannelStatus: return "a channel reports an error status";
    case DatagramError::kNonFinite: return "non-finite wavelength";
    case DatagramError::kOutOfBand: return "wavelength outside the band";
    case DatagramError::kNotAscending: return "wavelengths not ascending within a channel";
    case DatagramError::kCount: break;
  }
  return "?";
}

std::size_t encode_datagram(const InterrogatorSample& s, std::uint32_t sequence, std::uint32_t flags, std::uint8_t* buf,
                            std::size_t cap) noexcept {
  if (s.channels < 1 || s.channels > kMaxChannels) return 0;
  std::size_t total = 0;
  for (int c = 0; c < s.channels; ++c) total += static_cast<std::size_t>(s.peak_count[static_cast<std::size_t>(c)]);
  const std::size_t powers = (flags & flag::kPowersPresent) ? total : 0;
  const std::size_t n = kHeaderBytes + 4 * static_cast<std::size_t>(s.channels) + 8 * (total + powers) + 4;
  if (n > cap || n > kMaxDatagramBytes) return 0;
  rt::put_u32(buf, kMagic);
  buf[4] = kVersion;
  buf[5] = static_cast<std::uint8_t>(s.channels);
  rt::put_u16(buf + 6, static_cast<std::uint16_t>(kHeaderBytes));
  rt::put_u32(buf + 8, sequence);
  rt::put_u32(buf + 12, flags);
  rt::put_u64(buf + 16, s.sequence);
  rt::put_u64(buf + 24, static_cast<std::uint64_t>(s.timestamp_ns));
  std::uint8_t* p = buf + kHeaderBytes;
  for (int c = 0; c < s.channels; ++c, p += 4) {
    rt::put_u16(p, static_cast<std::uint16_t>(s.peak_count[static_cast<std::size_t>(c)]));
    rt::put_u16(p + 2, 0);
  }
  for (int c = 0; c < s.channels; ++c)
    for (int k = 0; k < s.peak_count[static_cast<std::size_t>(c)]; ++k, p += 8)
      rt::put_f64(p, s.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)]);
  for (std::size_t k = 0; k < powers; ++k, p += 8) rt::put_f64(p, 0.0);
  rt::put_u32(p, crc32(buf, static_cast<std::size_t>(p - buf)));
  return n;
}

DatagramError decode_datagram(const std::uint8_t* buf, std::size_t n, const DatagramLimits& lim, InterrogatorSample& out,
                              DatagramHeader& h) noexcept {
  if (buf == nullptr || n < kHeaderBytes + 4) return DatagramError::kTooShort;
  if (n > kMaxDatagramBytes) return DatagramError::kTooLong;
  if (rt::get_u32(buf) != kMagic) return DatagramError::kBadMagic;
  if (buf[4] != kVersion) return DatagramError::kBadVersion;
  if (rt::get_u16(buf + 6) != kHeaderBytes) return DatagramError::kBadHeaderLength;
  const int channels = buf[5];
  if (channels < 1 || channels > kMaxChannels || (lim.channels > 0 && channels != lim.channels)) return DatagramError::kBadChannelCount;
  if (n < kHeaderBytes + 4 * static_cast<std::size_t>(channels) + 4) return DatagramError::kLengthMismatch;
  h.sequence = rt::get_u32(buf + 8);
  h.flags = rt::get_u32(buf + 12);
  h.sample_number = rt::get_u64(buf + 16);
  h.timestamp_ns = static_cast<std::int64_t>(rt::get_u64(buf + 24));
  h.channels = channels;
  std::size_t total = 0;
  const std::uint8_t* p = buf + kHeaderBytes;
  for (int c = 0; c < channels; ++c) {
    const int k = rt::get_u16(p + 4 * c);
    if (k > kMaxPeaksPerChannel) return DatagramError::kTooManyPeaks;
    total += static_cast<std::size_t>(k);
  }
  h.total_peaks = static_cast<int>(total);
  const std::size_t powers = (h.flags & flag::kPowersPresent) ? total : 0;
  if (n != kHeaderBytes + 4 * static_cast<std::size_t>(channels) + 8 * (total + powers) + 4) return DatagramError::kLengthMismatch;
  if (rt::get_u32(buf + n - 4) != crc32(buf, n - 4)) return DatagramError::kBadCrc;
  if (h.flags & ~flag::kKnown) return DatagramError::kUnknownFlags;
  if (h.flags & flag::kInterrogatorError) return DatagramError::kInterrogatorError;
  for (int c = 0; c < channels; ++c)
    if (rt::get_u16(p + 4 * c + 2) != 0) return DatagramError::kChannelStatus;
  const std::uint8_t* w = p + 4 * channels;
  out.clear();
  out.channels = channels;
  out.sequence = h.sample_number;
  out.timestamp_ns = h.timestamp_ns;
  for (int c = 0; c < channels; ++c) {
    const int k = rt::get_u16(p + 4 * c);
    double prev = -1.0;
    for (int i = 0; i < k; ++i, w += 8) {
      const double v = rt::get_f64(w);
      if (!std::isfinite(v)) return DatagramError::kNonFinite;
      if (v < lim.min_nm || v > lim.max_nm) return DatagramError::kOutOfBand;
      if (v <= prev) return DatagramError::kNotAscending;
      prev = v;
      out.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(i)] = v;
    }
    out.peak_count[static_cast<std::size_t>(c)] = k;
  }
  return DatagramError::kOk;
}

}  // namespace pbn::interrogator
