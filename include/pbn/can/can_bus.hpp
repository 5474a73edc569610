#pragma once
// A classical CAN bus seen from one node: non-blocking send and receive of 8-byte frames.
// Two transports implement it: SocketCAN (CAN_RAW on can0/vcan0, the bench) and CAN-over-UDP
// (the same frames between processes on machines without AF_CAN). Both are opened by a
// non-real-time caller; send() and receive() are real-time safe: no allocation, no lock, no
// blocking system call (O_NONBLOCK), no exception.

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace pbn::can {

/// One classical CAN frame. `id` is the 11-bit (or 29-bit with kExtended) identifier.
struct Frame {
  static constexpr std::uint8_t kExtended = 1, kRtr = 2, kError = 4;
  std::uint32_t id = 0;
  std::uint8_t len = 0;
  std::uint8_t flags = 0;  ///< kExtended | kRtr | kError (an error frame: id = error class)
  std::array<std::uint8_t, 8> data{};
};

/// The bus state as the controller's interface sees it (from error frames, CiA 102 / ISO 11898).
enum class BusState : std::uint8_t { kActive, kWarning, kPassive, kBusOff };
const char* to_string(BusState s) noexcept;

/// Error classes of an error frame (linux/can/error.h, the same bit values on both transports).
namespace err {
constexpr std::uint32_t kTxTimeout = 0x001, kLostArbitration = 0x002, kController = 0x004, kProtocol = 0x008, kTransceiver = 0x010,
                        kNoAck = 0x020, kBusOff = 0x040, kBusError = 0x080, kRestarted = 0x100;
// data[1] of a kController error
constexpr std::uint8_t kCtrlRxWarning = 0x04, kCtrlTxWarning = 0x08, kCtrlRxPassive = 0x10, kCtrlTxPassive = 0x20, kCtrlActive = 0x40;
}  // namespace err

/// What an error frame says: the bus state it moves to (or none) and a description.
struct ErrorInfo {
  bool changes_state = false;
  BusState state = BusState::kActive;
  std::uint32_t classes = 0;
};
/// Decodes an error frame (flags & kError). Pure; any bytes are valid input.
ErrorInfo decode_error_frame(const Frame& f) noexcept;

enum class SendStatus : std::uint8_t { kOk, kQueueFull, kBusOff, kError };

struct BusCounters {
  std::uint64_t tx = 0, rx = 0;
  std::uint64_t tx_queue_full = 0;  ///< ENOBUFS / EAGAIN: counted as a fault by the master
  std::uint64_t tx_errors = 0, rx_errors = 0;
  std::uint64_t error_frames = 0, bus_off = 0, restarts = 0;  ///< restarts: CAN_ERR_RESTARTED frames
  std::uint64_t malformed = 0;                                ///< CAN-over-UDP datagrams that failed validation
};

/// A receive filter: a frame passes when (id & mask) == (filter.id & mask) (SocketCAN semantics).
struct Filter {
  std::uint32_t id = 0, mask = 0;
};

class Bus {
 public:
  virtual ~Bus() = default;
  /// Only frames that match one of the filters are received (error frames always are); an empty
  /// list receives everything. Non-real-time.
  virtual void set_filters(const std::vector<Filter>& filters) = 0;
  /// Queues one frame; never blocks.
  [[nodiscard]] virtual SendStatus send(const Frame& f) noexcept = 0;
  /// Takes one received frame (error frames included, flags kError); false when none is waiting.
  virtual bool receive(Frame& f) noexcept = 0;
  /// A file descriptor that becomes readable when a frame arrives (for poll in tests and tools).
  virtual int fd() const noexcept = 0;
  /// Restarts the controller after bus-off (non-real-time; may need CAP_NET_ADMIN). false when
  /// not permitted or not supported; `why` then says so. Touches only the (atomic) state, so it
  /// may run beside the real-time thread's send() and receive().
  virtual bool restart(std::string& why) = 0;
  virtual std::string describe() const = 0;

  /// Read by the real-time thread and by the thread that restarts the bus (atomic).
  BusState state() const noexcept { return state_.load(std::memory_order_acquire); }
  const BusCounters& counters() const noexcept { return counters_; }

 protected:
  /// Every transport passes its received error frames through here.
  void note_error_frame(const Frame& f) noexcept;
  /// Counts a send of `wanted` bytes that returned `written` (errno set when it failed).
  SendStatus note_send(long written, unsigned long wanted) noexcept;
  void set_state(BusState s) noexcept { state_.store(s, std::memory_order_release); }
  BusCounters counters_;

 private:
  std::atomic<BusState> state_{BusState::kActive};
};

/// Transport selection: "socketcan:IFACE" (e.g. socketcan:can0) or
/// "udp:LOCAL_PORT:PEER_HOST:PEER_PORT" (e.g. udp:47001:127.0.0.1:47002).
/// Throws std::runtime_error naming the spec and the system error.
std::unique_ptr<Bus> open_bus(const std::string& spec);

}  // namespace pbn::can
