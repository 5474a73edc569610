#pragma once
// The interrogators' own TCP streams (docs/interrogator-protocols.md): the Luna / Micron Optics
// Hyperion peak stream and FBGS ILLumiSense's length-prefixed ASCII records. Framing finds one
// record in a byte stream; decoding validates it and fills an InterrogatorSample, dropping a bad
// peak on its own (counted, PeakDrops) rather than the whole record; a channel whose status is
// not 0 loses its peaks and is counted. Every function is total (any bytes are valid input) and
// real-time safe: no allocation, no exception, no locale.
// The encoders serve pbn-virtual-bench; the tests decode captures written from the public
// descriptions by another program (test/data/make_interrogator_captures.py).

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "pbn/interrogator/datagram.hpp"

namespace pbn::interrogator {

/// interrogator.protocol: what the instrument (or its bridge) sends.
enum class Protocol : std::uint8_t {
  kPbn,          ///< pbn's UDP datagram (datagram.hpp)
  kHyperion,     ///< Luna / Micron Optics Hyperion peak stream, TCP (51972)
  kIllumisense,  ///< FBGS ILLumiSense TCP output (2055)
};
const char* to_string(Protocol p) noexcept;
/// "pbn", "hyperion", "illumisense"; false for anything else.
[[nodiscard]] bool parse_protocol(const std::string& name, Protocol& out) noexcept;
/// The instrument's default port (pbn: the controller's UDP port).
int default_port(Protocol p) noexcept;

constexpr std::size_t kHyperionReadHeaderBytes = 8, kHyperionPeaksHeaderBytes = 24;
constexpr std::size_t kIllumisensePrefixBytes = 4;
/// A record longer than this is taken as lost framing (the stream is reconnected).
constexpr std::size_t kMaxRecordBytes = 1u << 16;

/// One record found in a byte stream.
struct Frame {
  enum Status : std::uint8_t {
    kNeedMore,  ///< not yet a whole record
    kRecord,    ///< bytes [body, body + body_bytes) are one record; consume `total` bytes
    kLost,      ///< the prefix cannot start a record: the stream must be resynchronised
  } status = kNeedMore;
  std::size_t body = 0, body_bytes = 0, total = 0;
  std::uint8_t instrument_status = 0;  ///< Hyperion's read-header status (0 = success)
};
/// The next record at the start of buf[0, n). kPbn has no stream framing (kLost).
Frame next_frame(Protocol p, const std::uint8_t* buf, std::size_t n) noexcept;

enum class RecordError : std::uint8_t {
  kOk,
  kInstrumentError,  ///< Hyperion's status byte is not 0
  kBadHeader,        ///< header length, version or the time's fraction out of range
  kBadChannelCount,  ///< not the configured channel count
  kBadPeakCount,     ///< a negative count, or more than kMaxPeaksPerChannel
  kLengthMismatch,   ///< the record's length does not match its counts
  kBadField,         ///< ILLumiSense: a field that is not the number it must be, or missing
  kBadTime,          ///< ILLumiSense: date or time out of range
  kCount
};
const char* to_string(RecordError e) noexcept;

/// Peaks dropped one by one, by reason (the rest of the record is used).
struct PeakDrops {
  std::uint64_t non_finite = 0, out_of_band = 0, not_ascending = 0, overflow = 0;
  std::uint64_t channel_status = 0;  ///< channels whose status was not 0 (their peaks dropped)
  std::uint64_t peaks() const noexcept { return non_finite + out_of_band + not_ascending + overflow; }
};

/// Appends nm to channel c when it is finite, inside the band and above the channel's last kept
/// peak; otherwise counts why and drops it alone.
bool keep_peak(InterrogatorSample& s, int c, double nm, const DatagramLimits& lim, PeakDrops& drops) noexcept;

/// Decodes the record body of a kRecord frame (status: the frame's instrument_status).
/// On kOk `out` holds the sample: sequence = the source's sample number, timestamp_ns = its stamp.
[[nodiscard]] RecordError decode_record(Protocol p, const std::uint8_t* body, std::size_t n, std::uint8_t status, const DatagramLimits& lim,
                                        InterrogatorSample& out, PeakDrops& drops) noexcept;

/// Encodes one whole record (framing included) of s; status: per channel (null: all 0, Hyperion
/// has none). Returns the bytes written, 0 when it does not fit in cap.
std::size_t encode_record(Protocol p, const InterrogatorSample& s, const std::array<std::uint16_t, kMaxChannels>* status, std::uint8_t* buf,
                          std::size_t cap) noexcept;

/// Days since 1970-01-01 of a proleptic Gregorian date (Hinnant's days_from_civil).
std::int64_t days_from_civil(std::int64_t y, unsigned m, unsigned d) noexcept;

}  // namespace pbn::interrogator
