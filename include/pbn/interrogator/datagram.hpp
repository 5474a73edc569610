#pragma once
// pbn's interrogator datagram, version 1 (docs/interrogator-datagram.md): one sample of peak
// wavelengths per UDP datagram, little-endian, CRC-32 protected. A bridge beside the vendor's
// software (or pbn-virtual-bench) emits it. decode_datagram() is total: any bytes are valid
// input, and every rejection has its own reason.

#include <cstddef>
#include <cstdint>

#include "pbn/sensing/interrogator_sample.hpp"

namespace pbn::interrogator {

constexpr std::uint32_t kMagic = 0x494E4250u;  // "PBNI"
constexpr std::uint8_t kVersion = 1;
constexpr std::size_t kHeaderBytes = 32, kMaxDatagramBytes = 1400;
namespace flag {
constexpr std::uint32_t kInterrogatorError = 1u << 0, kUpstreamDrop = 1u << 1, kPowersPresent = 1u << 2, kClockUnsynced = 1u << 3;
constexpr std::uint32_t kKnown = 0x0F;
}  // namespace flag

struct DatagramHeader {
  std::uint32_t sequence = 0, flags = 0;
  std::uint64_t sample_number = 0;
  std::int64_t timestamp_ns = 0;
  int channels = 0, total_peaks = 0;
};

enum class DatagramError : std::uint8_t {
  kOk,
  kTooShort,
  kTooLong,
  kBadMagic,
  kBadVersion,
  kBadHeaderLength,
  kBadChannelCount,
  kTooManyPeaks,
  kLengthMismatch,
  kBadCrc,
  kUnknownFlags,
  kInterrogatorError,
  kChannelStatus,
  kNonFinite,
  kOutOfBand,
  kNotAscending,
  kCount
};
const char* to_string(DatagramError e) noexcept;

/// What a valid sample must satisfy besides the format.
struct DatagramLimits {
  double min_nm = 1500.0, max_nm = 1600.0;  ///< the interrogator's band
  int channels = 0;                         ///< required channel count (0: any up to kMaxChannels)
};

std::uint32_t crc32(const std::uint8_t* data, std::size_t n) noexcept;  ///< IEEE 802.3 (zlib)

/// Encodes a sample; returns the bytes written, 0 when it does not fit in cap (or 1400 bytes).
std::size_t encode_datagram(const InterrogatorSample& s, std::uint32_t sequence, std::uint32_t flags, std::uint8_t* buf,
                            std::size_t cap) noexcept;
/// Decodes and validates. On kOk `out` holds the sample (sequence = the source sample number).
DatagramError decode_datagram(const std::uint8_t* buf, std::size_t n, const DatagramLimits& limits, InterrogatorSample& out,
                              DatagramHeader& header) noexcept;

}  // namespace pbn::interrogator
