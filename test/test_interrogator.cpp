// The interrogator datagram (docs/interrogator-datagram.md) and its receiver on a real socket.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include "pbn/interrogator/receiver.hpp"

using namespace pbn;
using namespace pbn::interrogator;

namespace {
InterrogatorSample sample4x32(std::uint64_t n) {
  InterrogatorSample s;
  s.channels = 4;
  s.sequence = n;
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 32; ++k) s.add_peak(c, 1513.0 + 2.4 * k + 0.001 * c);
  return s;
}
std::size_t encode(const InterrogatorSample& s, std::uint32_t seq, std::uint8_t* buf) {
  return encode_datagram(s, seq, 0, buf, kMaxDatagramBytes);
}
// Re-seals a modified datagram with a correct CRC (to reach the checks behind the CRC).
void reseal(std::uint8_t* b, std::size_t n) {
  const std::uint32_t c = crc32(b, n - 4);
  for (int i = 0; i < 4; ++i) b[n - 4 + i] = static_cast<std::uint8_t>(c >> (8 * i));
}
}  // namespace

TEST(Datagram, TheCrcIsZlibsCrc32) {
  const char* s = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const std::uint8_t*>(s), 9), 0xCBF43926u);
}

TEST(Datagram, ThePapersSampleRoundTripsIn1076Bytes) {
  std::uint8_t buf[kMaxDatagramBytes];
  const InterrogatorSample s = sample4x32(77);
  const std::size_t n = encode(s, 5, buf);
  EXPECT_EQ(n, 32u + 16u + 128u * 8u + 4u);
  InterrogatorSample out;
  DatagramHeader h;
  ASSERT_EQ(decode_datagram(buf, n, DatagramLimits{}, out, h), DatagramError::kOk);
  EXPECT_EQ(h.sequence, 5u);
  EXPECT_EQ(out.sequence, 77u);
  EXPECT_EQ(out.peak_count[3], 32);
  EXPECT_EQ(out.peaks_nm[2][31], s.peaks_nm[2][31]);
}

TEST(Datagram, EveryKindOfBadDatagramIsRefusedWithItsReason) {
  std::uint8_t b[kMaxDatagramBytes];
  InterrogatorSample out;
  DatagramHeader h;
  const DatagramLimits lim{1500.0, 1600.0, 4};
  const std::size_t n = encode(sample4x32(1), 1, b);
  auto check = [&](DatagramError want, auto&& mutate, bool seal = true) {
    std::uint8_t c[kMaxDatagramBytes];
    std::memcpy(c, b, n);
    std::size_t m = n;
    mutate(c, m);
    if (seal) reseal(c, m);
    EXPECT_EQ(decode_datagram(c, m, lim, out, h), want) << to_string(want);
  };
  check(
      DatagramError::kTooShort, [](std::uint8_t*, std::size_t& m) { m = 20; }, false);
  check(DatagramError::kBadMagic, [](std::uint8_t* c, std::size_t&) { c[0] = 'X'; });
  check(DatagramError::kBadVersion, [](std::uint8_t* c, std::size_t&) { c[4] = 2; });
  check(DatagramError::kBadHeaderLength, [](std::uint8_t* c, std::size_t&) { c[6] = 40; });
  check(DatagramError::kBadChannelCount, [](std::uint8_t* c, std::size_t&) { c[5] = 3; });
  check(DatagramError::kTooManyPeaks, [](std::uint8_t* c, std::size_t&) { c[32] = 200; });
  check(DatagramError::kLengthMismatch, [](std::uint8_t* c, std::size_t&) { c[32] = 31; });
  check(
      DatagramError::kBadCrc, [](std::uint8_t* c, std::size_t&) { c[100] ^= 1; }, false);
  check(DatagramError::kUnknownFlags, [](std::uint8_t* c, std::size_t&) { c[14] = 1; });
  check(DatagramError::kInterrogatorError, [](std::uint8_t* c, std::size_t&) { c[12] = 1; });
  check(DatagramError::kChannelStatus, [](std::uint8_t* c, std::size_t&) { c[34] = 1; });
  auto put = [](std::uint8_t* c, int index, double v) { std::memcpy(c + 48 + 8 * index, &v, 8); };
  check(DatagramError::kNonFinite, [&](std::uint8_t* c, std::size_t&) { put(c, 3, std::numeric_limits<double>::quiet_NaN()); });
  check(DatagramError::kOutOfBand, [&](std::uint8_t* c, std::size_t&) { put(c, 0, 1400.0); });
  check(DatagramError::kNotAscending, [&](std::uint8_t* c, std::size_t&) { put(c, 5, 1513.0); });
}

namespace {
struct Sender {
  int fd;
  sockaddr_in to{};
  Sender(const char* from_ip, int port) {
    fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    inet_pton(AF_INET, from_ip, &a.sin_addr);
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    to.sin_family = AF_INET;
    to.sin_port = htons(static_cast<std::uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
  }
  ~Sender() { ::close(fd); }
  void send(std::uint32_t seq) {
    std::uint8_t b[kMaxDatagramBytes];
    const std::size_t n = encode(sample4x32(seq), seq, b);
    ::sendto(fd, b, n, 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
  }
};
}  // namespace

TEST(Receiver, KeepsTheNewestSampleAndCountsLossReorderingDuplicatesAndStrangers) {
  ReceiverConfig rc;
  rc.port = 0;  // any free port
  Receiver rx(rc);
  Sender ok("127.0.0.1", rx.port()), stranger("127.0.0.2", rx.port());
  InterrogatorSample s;
  for (std::uint32_t q : {1u, 2u, 5u, 4u, 5u}) ok.send(q);
  stranger.send(6);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_TRUE(rx.poll(s));
  EXPECT_EQ(s.sequence, 5u);
  const ReceiverCounters& c = rx.counters();
  EXPECT_EQ(c.accepted, 3u);
  EXPECT_EQ(c.lost, 2u) << "3 and 4 were missing when 5 came";
  EXPECT_EQ(c.stale, 1u) << "4 after 5";
  EXPECT_EQ(c.duplicates, 1u);
  EXPECT_EQ(c.wrong_source, 1u) << "127.0.0.2 is not the configured source";
  EXPECT_FALSE(rx.poll(s)) << "nothing new";
}

TEST(Receiver, ABadAddressIsRefusedNamingTheKey) {
  ReceiverConfig rc;
  rc.source_host = "interrogator.local";
  try {
    Receiver rx(rc);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("interrogator.source_host"), std::string::npos);
  }
}
