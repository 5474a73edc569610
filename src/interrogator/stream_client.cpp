#include "pbn/interrogator/stream_client.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace pbn::interrogator {

namespace {
constexpr std::size_t kRingItems = 32;
constexpr std::size_t kReadChunk = 1u << 16;
constexpr int kPollMs = 10;  // the thread's longest wait: how quickly it sees stop and timeouts

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}
void sleep_wall(double s) noexcept {
  if (!(s > 0.0)) return;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(s);
  ts.tv_nsec = static_cast<long>((s - static_cast<double>(ts.tv_sec)) * 1e9);
  nanosleep(&ts, nullptr);
}
bool same_layout(const InterrogatorSample& a, const InterrogatorSample& b) noexcept {
  if (a.channels != b.channels) return false;
  for (int c = 0; c < a.channels; ++c)
    if (a.peak_count[static_cast<std::size_t>(c)] != b.peak_count[static_cast<std::size_t>(c)]) return false;
  return true;
}
}  // namespace

void StreamConfig::validate() const {
  auto bad = [](const std::string& key, const std::string& range, double v) {
    throw std::invalid_argument("interrogator." + key + " = " + std::to_string(v) + " is out of range: allowed " + range);
  };
  if (protocol == Protocol::kPbn) throw std::invalid_argument("interrogator.protocol = \"pbn\" is a datagram, not a TCP stream");
  if (port < 0 || port > 65535) bad("port", "[0, 65535]", port);
  if (!(timeout_s > 0.0 && timeout_s <= 60.0)) bad("timeout_ms", "(0, 60000]", timeout_s * 1e3);
  if (!(reconnect_s >= 0.0 && reconnect_s <= 60.0)) bad("reconnect_ms", "[0, 60000]", reconnect_s * 1e3);
  if (!(rate_hz >= 0.0 && rate_hz <= 100000.0)) bad("rate_hz", "[0, 100000]", rate_hz);
  if (!(time_scale > 0.0)) bad("time_scale", "(0, inf)", time_scale);
  if (priority < 0 || priority > 98) bad("priority", "[0, 98]", priority);
  in_addr a{};
  if (inet_pton(AF_INET, host.c_str(), &a) != 1) throw std::invalid_argument("interrogator.host = \"" + host + "\" is not an IPv4 address");
}

StreamClient::StreamClient(const StreamConfig& cfg) : cfg_(cfg) {
  cfg_.validate();
  port_ = cfg_.port > 0 ? cfg_.port : default_port(cfg_.protocol);
  in_addr a{};
  (void)inet_pton(AF_INET, cfg_.host.c_str(), &a);
  addr_ = a.s_addr;
  period_ns_ = cfg_.rate_hz > 0.0 ? static_cast<std::int64_t>(std::llround(1e9 / cfg_.rate_hz)) : 0;
  ring_ = std::make_unique<rt::SpscRing<Item>>(kRingItems);
  buf_.resize(kMaxRecordBytes + kReadChunk);
  thread_ = std::thread([this] { run(); });
  sched_ = "stream thread SCHED_OTHER";
  if (cfg_.priority > 0) {
    sched_param sp{};
    sp.sched_priority = cfg_.priority;
    const int e = pthread_setschedparam(thread_.native_handle(), SCHED_FIFO, &sp);
    sched_ = e == 0 ? "stream thread SCHED_FIFO " + std::to_string(cfg_.priority)
                    : sched_ + " (SCHED_FIFO " + std::to_string(cfg_.priority) + " refused: " + std::strerror(e) + ")";
  }
}

std::string StreamClient::describe() const {
  std::string s = std::string(to_string(cfg_.protocol)) + " over tcp to " + cfg_.host + ":" + std::to_string(port_);
  if (cfg_.rate_hz > 0.0)
    s += ", at " + std::to_string(static_cast<long>(std::lround(cfg_.rate_hz))) + " Hz (" + (cfg_.average ? "mean" : "newest") + ")";
  return s + ", " + sched_;
}

StreamClient::~StreamClient() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

bool StreamClient::poll(InterrogatorSample& out) noexcept {
  bool fresh = false;
  while (ring_->pop(item_)) {
    counters_ = item_.counters;
    if (item_.has_sample) out = item_.sample, fresh = true;
  }
  return fresh;
}

void StreamClient::hand_over(bool has_sample, const InterrogatorSample* s) noexcept {
  Item* slot = ring_->claim();
  if (slot == nullptr) return;  // the real-time thread is behind by a whole ring: this one is dropped (counted by the ring)
  slot->has_sample = has_sample;
  if (has_sample) slot->sample = *s;
  slot->counters = mine_;
  ring_->commit();
  handed_ = true;
}

int StreamClient::connect_once() noexcept {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return ++mine_.socket_errors, -1;
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(static_cast<std::uint16_t>(port_));
  sa.sin_addr.s_addr = addr_;
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) != 0) {
    if (errno != EINPROGRESS) return ::close(fd), -1;
    pollfd p{fd, POLLOUT, 0};
    const int wait_ms = static_cast<int>(std::ceil(cfg_.timeout_s / cfg_.time_scale * 1e3));
    int err = 0;
    socklen_t len = sizeof err;
    if (::poll(&p, 1, wait_ms) != 1 || ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len) != 0 || err != 0) return ::close(fd), -1;
  }
  return fd;
}

void StreamClient::on_record(InterrogatorSample& s) noexcept {
  const std::int64_t host_ns = monotonic_ns();
  s.host_ns = host_ns;
  // Loss and order on the source's own sample numbers (every record, before any decimation).
  if (have_seq_) {
    if (s.sequence == last_seq_)
      ++mine_.duplicates;
    else if (s.sequence < last_seq_)
      ++mine_.restarts;
    else
      mine_.lost += s.sequence - last_seq_ - 1;
  }
  have_seq_ = true;
  last_seq_ = s.sequence;
  ++mine_.accepted;
  if (period_ns_ <= 0) return hand_over(true, &s);
  // The configured rate on the source's clock (the host's, scaled, for a source without stamps).
  const std::int64_t stamp =
      s.timestamp_ns != 0 ? s.timestamp_ns : static_cast<std::int64_t>(static_cast<double>(host_ns) * cfg_.time_scale);
  if (cfg_.average) {
    if (acc_n_ > 0 && !same_layout(acc_, s)) mine_.combined += static_cast<std::uint64_t>(acc_n_), acc_n_ = 0;  // a new layout: start again
    if (acc_n_ == 0) acc_ = s, acc_t0_ns_ = stamp, acc_dt_ns_ = 0.0;
    for (int c = 0; c < s.channels; ++c)
      for (int k = 0; k < s.peak_count[static_cast<std::size_t>(c)]; ++k)
        sum_nm_[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)] =
            (acc_n_ == 0 ? 0.0 : sum_nm_[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)]) +
            s.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)];
    acc_dt_ns_ += static_cast<double>(stamp - acc_t0_ns_);
    ++acc_n_;
  }
  if (have_emit_ && stamp < next_emit_ns_) {
    if (!cfg_.average) ++mine_.combined;
    return;
  }
  next_emit_ns_ = have_emit_ && next_emit_ns_ + period_ns_ > stamp ? next_emit_ns_ + period_ns_ : stamp + period_ns_;
  have_emit_ = true;
  if (!cfg_.average) return hand_over(true, &s);
  // The period's mean: each peak's wavelength, and the stamps; the newest record's number.
  const double inv = 1.0 / acc_n_;
  for (int c = 0; c < acc_.channels; ++c)
    for (int k = 0; k < acc_.peak_count[static_cast<std::size_t>(c)]; ++k)
      acc_.peaks_nm[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)] =
          sum_nm_[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)] * inv;
  acc_.timestamp_ns = acc_t0_ns_ + static_cast<std::int64_t>(std::llround(acc_dt_ns_ * inv));
  acc_.first_stamp_ns = acc_n_ > 1 ? acc_t0_ns_ : 0;
  acc_.sequence = s.sequence;
  acc_.host_ns = host_ns;
  mine_.combined += static_cast<std::uint64_t>(acc_n_ - 1);
  acc_n_ = 0;
  hand_over(true, &acc_);
}

long StreamClient::parse(std::size_t have) noexcept {
  std::size_t off = 0;
  for (;;) {
    const Frame f = next_frame(cfg_.protocol, buf_.data() + off, have - off);
    if (f.status == Frame::kNeedMore) break;
    if (f.status == Frame::kLost) return ++mine_.invalid, -1;
    ++mine_.datagrams;
    PeakDrops drops;
    const RecordError e =
        decode_record(cfg_.protocol, buf_.data() + off + f.body, f.body_bytes, f.instrument_status, cfg_.limits, rec_, drops);
    mine_.dropped_peaks += drops.peaks();
    mine_.channel_faults += drops.channel_status;
    if (e == RecordError::kOk)
      on_record(rec_);
    else
      ++mine_.invalid;
    off += f.total;
  }
  return static_cast<long>(off);
}

void StreamClient::run() {
  while (!stop_.load()) {
    const int fd = connect_once();
    if (fd < 0) {
      sleep_wall(std::max(cfg_.reconnect_s / cfg_.time_scale, 1e-3));
      continue;
    }
    ++mine_.connects;
    connected_.store(true);
    have_seq_ = have_emit_ = false;
    acc_n_ = 0;
    hand_over(false, nullptr);
    std::size_t have = 0;
    std::int64_t last_rx = monotonic_ns();
    const auto silence_ns = static_cast<std::int64_t>(cfg_.timeout_s / cfg_.time_scale * 1e9);
    while (!stop_.load()) {
      pollfd p{fd, POLLIN, 0};
      const int r = ::poll(&p, 1, kPollMs);
      if (r > 0) {
        const ssize_t n = ::recv(fd, buf_.data() + have, buf_.size() - have, MSG_DONTWAIT);
        if (n == 0) break;  // the instrument closed the connection
        if (n < 0) {
          if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
          ++mine_.socket_errors;
          break;
        }
        have += static_cast<std::size_t>(n);
        last_rx = monotonic_ns();
        // Acknowledge at once: an instrument that leaves Nagle's algorithm on holds each small
        // record until the last one is acknowledged, and Linux delays an ACK by up to 40 ms.
        // It helps only a little (a Hyperion run against a virtual instrument without
        // TCP_NODELAY: worst sample delay 32 ms physical, 40 ms without it; 3 ms once the
        // instrument sets TCP_NODELAY). TCP_QUICKACK does not stay set: it is set after every read.
        const int one = 1;
        (void)::setsockopt(fd, IPPROTO_TCP, TCP_QUICKACK, &one, sizeof one);
        const ReceiverCounters before = mine_;
        handed_ = false;
        const long used = parse(have);
        // Records that gave no sample (refused, or combined into the next one) still count now.
        if (!handed_ && std::memcmp(&before, &mine_, sizeof before) != 0) hand_over(false, nullptr);
        if (used < 0) break;  // framing lost: a new connection starts on a record boundary
        std::memmove(buf_.data(), buf_.data() + used, have - static_cast<std::size_t>(used));
        have -= static_cast<std::size_t>(used);
      } else if (r < 0 && errno != EINTR) {
        ++mine_.socket_errors;
        break;
      }
      if (monotonic_ns() - last_rx > silence_ns) {
        ++mine_.timeouts;
        break;
      }
    }
    ::close(fd);
    connected_.store(false);
    ++mine_.disconnects;
    hand_over(false, nullptr);
    if (!stop_.load()) sleep_wall(cfg_.reconnect_s / cfg_.time_scale);
  }
}

}  // namespace pbn::interrogator
