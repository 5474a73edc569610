// The instruments' own streams (docs/interrogator-protocols.md): byte captures written from the
// public descriptions by another program (test/data/make_interrogator_captures.py) decoded
// record by record, and the StreamClient against a real TCP server in this process: reconnects,
// timeouts, the configured rate, and a poll() that allocates nothing.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iterator>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "pbn/interrogator/stream_client.hpp"

using namespace pbn;
using namespace pbn::interrogator;

namespace {
std::vector<std::uint8_t> capture(const char* name) {
  std::ifstream f(std::string(PBN_SOURCE_DIR) + "/test/data/" + name, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}
DatagramLimits four_channels() {
  DatagramLimits l;
  l.channels = 4;
  return l;
}
// The capture script's peaks: channel c, grating k, shifted by shift_pm.
double peak(int c, int k, double shift_pm = 0.0) { return 1530.0 + 2.4 * k + 0.001 * c + 0.001 * shift_pm; }

struct Decoded {
  std::vector<RecordError> errors;
  std::vector<InterrogatorSample> samples;
  PeakDrops drops;
  std::size_t left = 0;
};
// Feeds the bytes through the framing `chunk` bytes at a time, as TCP may deliver them.
Decoded decode_stream(Protocol p, const std::vector<std::uint8_t>& bytes, std::size_t chunk) {
  Decoded d;
  std::vector<std::uint8_t> buf;
  for (std::size_t at = 0; at < bytes.size(); at += chunk) {
    buf.insert(buf.end(), bytes.begin() + static_cast<long>(at), bytes.begin() + static_cast<long>(std::min(bytes.size(), at + chunk)));
    for (;;) {
      const Frame f = next_frame(p, buf.data(), buf.size());
      if (f.status != Frame::kRecord) {
        EXPECT_NE(f.status, Frame::kLost);
        break;
      }
      InterrogatorSample s;
      d.errors.push_back(decode_record(p, buf.data() + f.body, f.body_bytes, f.instrument_status, four_channels(), s, d.drops));
      if (d.errors.back() == RecordError::kOk) d.samples.push_back(s);
      buf.erase(buf.begin(), buf.begin() + static_cast<long>(f.total));
    }
  }
  d.left = buf.size();
  return d;
}
}  // namespace

TEST(HyperionStream, ACaptureDecodesRecordByRecordWhateverTheTcpChunks) {
  const auto bytes = capture("hyperion_peaks.bin");
  ASSERT_EQ(bytes.size(), 691u) << "test/data/hyperion_peaks.bin";
  for (std::size_t chunk : {1u, 7u, 100u, 4096u}) {
    const Decoded d = decode_stream(Protocol::kHyperion, bytes, chunk);
    ASSERT_EQ(d.errors.size(), 5u) << "chunk " << chunk;
    EXPECT_EQ(d.left, 0u);
    EXPECT_EQ(d.errors[2], RecordError::kInstrumentError) << "status byte 1 (its message text skipped)";
    EXPECT_EQ(d.errors[3], RecordError::kBadChannelCount) << "a header length of 30 is 3 channels";
    ASSERT_EQ(d.samples.size(), 3u);
    const InterrogatorSample& a = d.samples[0];
    EXPECT_EQ(a.sequence, 1000u);
    EXPECT_EQ(a.timestamp_ns, 1765000000LL * 1000000000LL + 123456789LL);
    ASSERT_EQ(a.channels, 4);
    for (int c = 0; c < 4; ++c) {
      ASSERT_EQ(a.peak_count[static_cast<std::size_t>(c)], 3);
      for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(a.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)], peak(c, k));
    }
    // The second record: its NaN and its out-of-band peak dropped alone, the other ten kept.
    const InterrogatorSample& b = d.samples[1];
    EXPECT_EQ(b.peak_count[0], 3);
    EXPECT_EQ(b.peak_count[1], 2);
    EXPECT_DOUBLE_EQ(b.peaks_nm[1][1], peak(1, 2, 1.0));
    EXPECT_EQ(b.peak_count[2], 2);
    EXPECT_DOUBLE_EQ(b.peaks_nm[2][0], peak(2, 1, 1.0));
    EXPECT_EQ(d.drops.non_finite, 1u);
    EXPECT_EQ(d.drops.out_of_band, 1u);
    EXPECT_EQ(d.samples[2].sequence, 1004u);
  }
}

TEST(IllumisenseStream, ACaptureDecodesWithEachChannelsStatusAndEachPeakJudgedAlone) {
  const auto bytes = capture("illumisense_records.bin");
  ASSERT_FALSE(bytes.empty()) << "test/data/illumisense_records.bin";
  for (std::size_t chunk : {1u, 13u, 4096u}) {
    const Decoded d = decode_stream(Protocol::kIllumisense, bytes, chunk);
    ASSERT_EQ(d.errors.size(), 5u) << "chunk " << chunk;
    EXPECT_EQ(d.errors[3], RecordError::kBadField) << "\"15x3.2\" is no wavelength: the record is broken";
    ASSERT_EQ(d.samples.size(), 4u);
    const InterrogatorSample& a = d.samples[0];
    EXPECT_EQ(a.sequence, 5000u);
    // 2026-12-17 10:20:30.25 UTC
    EXPECT_EQ(a.timestamp_ns, ((days_from_civil(2026, 12, 17) * 86400 + 10 * 3600 + 20 * 60 + 30) * 1000000000LL) + 250000000LL);
    for (int c = 0; c < 4; ++c)
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)], peak(c, k), 1e-9);
    // Channel 3 reported status 4: its peaks are dropped, the other channels are used.
    const InterrogatorSample& b = d.samples[1];
    EXPECT_EQ(b.peak_count[2], 0);
    EXPECT_EQ(b.peak_count[0], 3);
    EXPECT_EQ(b.peak_count[3], 3);
    EXPECT_EQ(d.drops.channel_status, 1u);
    // "nan" and 1620 nm (out of the 1500-1600 nm band) dropped alone.
    const InterrogatorSample& c3 = d.samples[2];
    EXPECT_EQ(c3.peak_count[0], 2);
    EXPECT_EQ(c3.peak_count[3], 2);
    EXPECT_NEAR(c3.peaks_nm[3][0], peak(3, 1, 2.0), 1e-9);
    EXPECT_EQ(d.drops.non_finite, 1u);
    EXPECT_EQ(d.drops.out_of_band, 1u);
    EXPECT_EQ(d.samples[3].sequence, 5004u);
  }
}

TEST(StreamProtocols, TheEncodersWriteWhatTheDecodersReadForEveryProtocol) {
  InterrogatorSample s;
  s.channels = 4;
  s.sequence = 77;
  s.timestamp_ns = 1765000000LL * 1000000000LL + 5;
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 32; ++k) s.add_peak(c, 1513.0 + 2.4 * k + 0.000123 * c);
  for (Protocol p : {Protocol::kHyperion, Protocol::kIllumisense}) {
    std::uint8_t buf[1 << 14];
    const std::size_t n = encode_record(p, s, nullptr, buf, sizeof buf);
    ASSERT_GT(n, 0u) << to_string(p);
    const Frame f = next_frame(p, buf, n);
    ASSERT_EQ(f.status, Frame::kRecord);
    EXPECT_EQ(f.total, n);
    InterrogatorSample out;
    PeakDrops drops;
    ASSERT_EQ(decode_record(p, buf + f.body, f.body_bytes, f.instrument_status, four_channels(), out, drops), RecordError::kOk)
        << to_string(p);
    EXPECT_EQ(out.sequence, 77u);
    EXPECT_EQ(out.timestamp_ns, s.timestamp_ns);
    for (int c = 0; c < 4; ++c)
      for (int k = 0; k < 32; ++k)
        EXPECT_NEAR(out.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)],
                    s.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)], 1e-6);
    EXPECT_EQ(next_frame(p, buf, n - 1).status, Frame::kNeedMore);
  }
  const std::uint8_t huge[8] = {0x7F, 0xFF, 0xFF, 0xFF, 0, 0, 0, 0};
  EXPECT_EQ(next_frame(Protocol::kIllumisense, huge, 8).status, Frame::kLost) << "a 2 GB record is lost framing";
}

namespace {
// A TCP server on 127.0.0.1 that accepts one client at a time and writes what it is told.
class Server {
 public:
  Server() {
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    EXPECT_EQ(::listen(fd_, 4), 0);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~Server() {
    drop();
    ::close(fd_);
  }
  int port() const { return port_; }
  void accept_one() { client_ = ::accept(fd_, nullptr, nullptr); }
  void send(const std::vector<std::uint8_t>& b) {
    ASSERT_EQ(::send(client_, b.data(), b.size(), MSG_NOSIGNAL), static_cast<ssize_t>(b.size()));
  }
  void drop() {
    if (client_ >= 0) ::close(client_);
    client_ = -1;
  }

 private:
  int fd_ = -1, client_ = -1, port_ = 0;
};

std::vector<std::uint8_t> record(Protocol p, std::uint64_t n, std::int64_t t_ns, double shift_nm = 0.0) {
  InterrogatorSample s;
  s.channels = 4;
  s.sequence = n;
  s.timestamp_ns = t_ns;
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 8; ++k) s.add_peak(c, 1513.0 + 2.4 * k + shift_nm);
  std::vector<std::uint8_t> b(1 << 14);
  b.resize(encode_record(p, s, nullptr, b.data(), b.size()));
  return b;
}

// Polls until pred() or two seconds pass.
template <typename F>
bool eventually(F pred) {
  for (int i = 0; i < 400; ++i) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}
StreamConfig client_config(Protocol p, int port) {
  StreamConfig c;
  c.protocol = p;
  c.port = port;
  c.timeout_s = 0.3;
  c.reconnect_s = 0.02;
  c.limits.channels = 4;
  return c;
}
}  // namespace

TEST(StreamClient, AfterTheInstrumentDropsTheConnectionItReconnectsAndTheSamplesFlowAgain) {
  Server srv;
  StreamClient cl(client_config(Protocol::kHyperion, srv.port()));
  srv.accept_one();
  InterrogatorSample s;
  srv.send(record(Protocol::kHyperion, 1, 1000));
  ASSERT_TRUE(eventually([&] { return cl.poll(s); }));
  EXPECT_EQ(s.sequence, 1u);
  EXPECT_GT(s.host_ns, 0) << "the arrival on the host's clock is kept beside the source's stamp";
  srv.drop();
  srv.accept_one();  // the client comes back by itself
  srv.send(record(Protocol::kHyperion, 5, 5000));
  ASSERT_TRUE(eventually([&] { return cl.poll(s) && s.sequence == 5u; }));
  EXPECT_EQ(cl.counters().connects, 2u);
  EXPECT_EQ(cl.counters().disconnects, 1u);
  EXPECT_EQ(cl.counters().lost, 0u) << "a new connection starts a new count";
}

TEST(StreamClient, AConnectionThatFallsSilentIsGivenUpAndMadeAgain) {
  Server srv;
  StreamClient cl(client_config(Protocol::kIllumisense, srv.port()));
  srv.accept_one();  // connected, and then nothing is sent
  InterrogatorSample s;
  srv.accept_one();  // the second connection: after the 0.3 s timeout
  srv.send(record(Protocol::kIllumisense, 9, 9000));
  ASSERT_TRUE(eventually([&] { return cl.poll(s); }));
  EXPECT_EQ(s.sequence, 9u);
  EXPECT_GE(cl.counters().timeouts, 1u);
}

TEST(StreamClient, BrokenFramingIsResynchronisedByANewConnectionAndABrokenRecordAlone) {
  Server srv;
  StreamClient cl(client_config(Protocol::kHyperion, srv.port()));
  srv.accept_one();
  auto broken = record(Protocol::kHyperion, 2, 2000);
  broken[kHyperionReadHeaderBytes] = 3;  // a header length of 3: the record is refused, framing holds
  srv.send(broken);
  srv.send(record(Protocol::kHyperion, 3, 3000));
  InterrogatorSample s;
  ASSERT_TRUE(eventually([&] { return cl.poll(s); }));
  EXPECT_EQ(s.sequence, 3u);
  EXPECT_EQ(cl.counters().invalid, 1u);
  EXPECT_EQ(cl.counters().disconnects, 0u);
  srv.send({0, 0, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x7F});  // a 2 GB content length: framing is lost
  srv.accept_one();
  srv.send(record(Protocol::kHyperion, 4, 4000));
  ASSERT_TRUE(eventually([&] { return cl.poll(s) && s.sequence == 4u; }));
  EXPECT_EQ(cl.counters().disconnects, 1u);
}

TEST(StreamClient, ThousandHertzIsBroughtToTheConfiguredRateByTheNewestOrByTheMean) {
  for (bool average : {false, true}) {
    Server srv;
    StreamConfig c = client_config(Protocol::kHyperion, srv.port());
    c.rate_hz = 250.0;  // one sample per 4 ms of the source's stamps
    c.average = average;
    StreamClient cl(c);
    srv.accept_one();
    std::vector<InterrogatorSample> got;
    InterrogatorSample s;
    for (int i = 0; i < 12; ++i) {  // 1 kHz, wavelengths rising 1 pm per record, one at a time
      srv.send(record(Protocol::kHyperion, 100 + i, 1000000000LL + i * 1000000LL, 0.001 * i));
      ASSERT_TRUE(eventually([&] {
        if (cl.poll(s)) got.push_back(s);
        return cl.counters().accepted == static_cast<std::uint64_t>(i + 1);
      }));
    }
    ASSERT_EQ(got.size(), 3u) << (average ? "average" : "newest");
    EXPECT_EQ(cl.counters().combined, average ? 6u : 9u) << "the mean of 9-11 is still being gathered";
    EXPECT_EQ(cl.counters().accepted, 12u);
    if (!average) {  // records 0, 4, 8
      EXPECT_EQ(got[1].sequence, 104u);
      EXPECT_NEAR(got[1].peaks_nm[0][0], 1513.004, 1e-9);
      EXPECT_EQ(got[1].first_stamp_ns, 0) << "a single record";
    } else {  // 0 alone (the first), then the mean of 1-4, of 5-8
      EXPECT_EQ(got[1].sequence, 104u);
      EXPECT_NEAR(got[1].peaks_nm[0][0], 1513.0025, 1e-9);
      EXPECT_EQ(got[1].timestamp_ns, 1000000000LL + 2500000LL);
      EXPECT_EQ(got[1].first_stamp_ns, 1000000000LL + 1000000LL) << "the mean's oldest record, for the straddle check";
      EXPECT_EQ(got[0].first_stamp_ns, 0) << "record 0 alone is no mean";
      EXPECT_NEAR(got[2].peaks_nm[2][7], 1513.0 + 2.4 * 7 + 0.0065, 1e-9);
    }
  }
}

TEST(StreamClient, ABadConfigurationNamesItsKeyAndRange) {
  StreamConfig c;
  c.host = "interrogator.local";
  EXPECT_THROW(
      {
        try {
          StreamClient cl(c);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("interrogator.host"), std::string::npos) << e.what();
          throw;
        }
      },
      std::invalid_argument);
  c.host = "127.0.0.1";
  c.timeout_s = 0.0;
  try {
    StreamClient cl(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("interrogator.timeout_ms"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("(0, 60000]"), std::string::npos) << e.what();
  }
}

TEST(StreamClient, NeitherPollNorTheStreamThreadAllocatesPerRecord) {
  Server srv;
  StreamClient cl(client_config(Protocol::kHyperion, srv.port()));
  srv.accept_one();
  std::vector<std::vector<std::uint8_t>> records;
  for (int i = 0; i < 20; ++i) records.push_back(record(Protocol::kHyperion, 10 + i, 10000 + i));
  InterrogatorSample s;
  ASSERT_TRUE(eventually([&] { return cl.connected(); }));
  std::size_t allocations = 0;
  {
    test::AllocationScope scope;  // counts on every thread: the stream thread's framing and decoding too
    for (const auto& r : records) {
      srv.send(r);
      (void)cl.poll(s);
    }
    eventually([&] {
      (void)cl.poll(s);
      return s.sequence == 29u;
    });
    allocations = scope.count();
  }
  EXPECT_EQ(s.sequence, 29u);
  EXPECT_EQ(allocations, 0u);
}
