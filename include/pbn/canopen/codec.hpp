#pragma once
// CANopen (CiA 301) and the CiA 402 drive profile on the wire: COB-IDs, NMT, SYNC, heartbeat,
// expedited SDO, EMCY and the PDOs pbn maps, plus the CiA 402 statusword decoding and
// controlword commands. Every function is pure, allocation-free and total: any frame is valid
// input to a decoder (the fuzz targets call them with arbitrary bytes).
// ../shared/docs/protocols.md section 1 lists the sources.

#include <cstdint>

#include "pbn/can/can_bus.hpp"

namespace pbn::canopen {

using can::Frame;

// ---- COB-IDs (default connection set) ----
constexpr std::uint32_t kNmtId = 0x000, kSyncId = 0x080, kEmcyBase = 0x080, kTpdo1Base = 0x180, kRpdo1Base = 0x200, kSdoTxBase = 0x580,
                        kSdoRxBase = 0x600, kHeartbeatBase = 0x700;
constexpr bool valid_node(int id) { return id >= 1 && id <= 127; }

// ---- NMT ----
enum class NmtCommand : std::uint8_t { kStart = 0x01, kStop = 0x02, kPreOperational = 0x80, kResetNode = 0x81, kResetComm = 0x82 };
enum class NmtState : std::uint8_t { kBootUp = 0x00, kStopped = 0x04, kOperational = 0x05, kPreOperational = 0x7F, kUnknown = 0xFF };
const char* to_string(NmtState s) noexcept;
Frame nmt(NmtCommand cmd, std::uint8_t node) noexcept;  ///< node 0 = all
Frame sync_frame() noexcept;
Frame heartbeat(std::uint8_t node, NmtState s) noexcept;
/// A heartbeat or boot-up frame of some node: its id and state; false for any other frame.
bool decode_heartbeat(const Frame& f, std::uint8_t& node, NmtState& state) noexcept;
/// An NMT command addressed to `self` (or to all): false for any other frame.
bool decode_nmt(const Frame& f, std::uint8_t self, NmtCommand& cmd) noexcept;

// ---- SDO, expedited transfers ----
enum class SdoKind : std::uint8_t { kUploadRequest, kUploadResponse, kDownloadRequest, kDownloadResponse, kAbort, kUnsupported };
struct Sdo {
  SdoKind kind = SdoKind::kUnsupported;
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint32_t value = 0;  ///< data (requests/responses) or the abort code
  std::uint8_t size = 0;    ///< 1..4 data bytes (0: size not indicated)
};
Frame sdo_upload_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept;
Frame sdo_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) noexcept;
/// Server side: responses and aborts from node to the client.
Frame sdo_upload_response(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) noexcept;
Frame sdo_download_response(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept;
Frame sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t code, bool from_server) noexcept;
/// Decodes an SDO frame of `node` in either direction (from_server: 0x580 + id, else 0x600 + id).
/// false when the frame is not an SDO of that node or is malformed.
bool decode_sdo(const Frame& f, std::uint8_t node, bool from_server, Sdo& out) noexcept;
/// The CiA 301 text of an abort code ("object does not exist", ...).
const char* sdo_abort_text(std::uint32_t code) noexcept;
namespace abort_code {
constexpr std::uint32_t kTimeout = 0x05040000, kBadCommand = 0x05040001, kUnsupportedAccess = 0x06010000, kWriteOnly = 0x06010001,
                        kReadOnly = 0x06010002, kNoObject = 0x06020000, kNotMappable = 0x06040041, kLengthMismatch = 0x06070010,
                        kNoSubindex = 0x06090011, kValueRange = 0x06090030, kGeneral = 0x08000000, kDeviceState = 0x08000022;
}

// ---- EMCY ----
struct Emcy {
  std::uint16_t code = 0;  ///< 0x0000 = error reset / no error
  std::uint8_t reg = 0;    ///< error register 0x1001
  std::uint8_t vendor[5] = {};
};
Frame emcy(std::uint8_t node, const Emcy& e) noexcept;
bool decode_emcy(const Frame& f, std::uint8_t& node, Emcy& out) noexcept;
/// A description of an EMCY code by its CiA 301 / 402 class and the Maxon EPOS4 codes pbn's
/// simulated drives raise (e.g. 0x8611 "following error").
const char* emcy_text(std::uint16_t code) noexcept;

// ---- CiA 402 ----
enum class DriveState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown
};
const char* to_string(DriveState s) noexcept;
DriveState decode_statusword(std::uint16_t sw) noexcept;
namespace sw {
constexpr std::uint16_t kFault = 1u << 3, kWarning = 1u << 7, kRemote = 1u << 9, kTargetReached = 1u << 10, kInternalLimit = 1u << 11,
                        kSetpointAck = 1u << 12, kFollowingError = 1u << 13;
// Homing mode (6): bit 12 homing attained, bit 13 homing error (the same bits as above, read in mode 6).
constexpr std::uint16_t kHomingAttained = 1u << 12, kHomingError = 1u << 13;
}  // namespace sw
namespace cw {
constexpr std::uint16_t kShutdown = 0x0006, kSwitchOn = 0x0007, kEnableOperation = 0x000F, kDisableVoltage = 0x0000, kQuickStop = 0x0002,
                        kFaultReset = 0x0080, kNewSetpoint = 1u << 4, kChangeImmediately = 1u << 5, kHalt = 1u << 8,
                        kHomingStart = 1u << 4;  // homing mode: bit 4 starts the homing operation
}
enum class Mode : std::int8_t { kProfilePosition = 1, kHoming = 6, kCyclicSynchronousPosition = 8 };
/// CiA 402 homing methods (0x6098) pbn names: on the current position (the needle aligned at the
/// entry by hand), and on a limit switch without an index pulse.
namespace homing {
constexpr std::int8_t kNone = 0, kNegativeLimitSwitch = 17, kPositiveLimitSwitch = 18, kCurrentPosition = 37;
}

// ---- The PDOs pbn maps (docs/canopen.md) ----
// RPDO1 (0x200 + id): controlword (0x6040, u16) + target position (0x607A, i32) = 6 bytes.
// TPDO1 (0x180 + id): statusword (0x6041, u16) + position actual (0x6064, i32) = 6 bytes, every SYNC.
Frame rpdo1(std::uint8_t node, std::uint16_t controlword, std::int32_t target_inc) noexcept;
bool decode_rpdo1(const Frame& f, std::uint8_t node, std::uint16_t& controlword, std::int32_t& target_inc) noexcept;
Frame tpdo1(std::uint8_t node, std::uint16_t statusword, std::int32_t position_inc) noexcept;
bool decode_tpdo1(const Frame& f, std::uint8_t node, std::uint16_t& statusword, std::int32_t& position_inc) noexcept;

// ---- object indices pbn uses ----
namespace od {
constexpr std::uint16_t kIdentity = 0x1018, kErrorRegister = 0x1001, kConsumerHeartbeat = 0x1016, kProducerHeartbeat = 0x1017,
                        kRpdo1Comm = 0x1400, kRpdo1Map = 0x1600, kTpdo1Comm = 0x1800, kTpdo1Map = 0x1A00, kControlword = 0x6040,
                        kStatusword = 0x6041, kModes = 0x6060, kModesDisplay = 0x6061, kPositionActual = 0x6064, kFollowingWindow = 0x6065,
                        kTargetPosition = 0x607A, kSoftwareLimits = 0x607D, kProfileVelocity = 0x6081, kProfileAcceleration = 0x6083,
                        kProfileDeceleration = 0x6084, kQuickStopDeceleration = 0x6085, kInterpolationPeriod = 0x60C2,
                        kSupportedModes = 0x6502, kHomeOffset = 0x607C, kHomingMethod = 0x6098, kHomingSpeeds = 0x6099,
                        kHomingAcceleration = 0x609A;
}

}  // namespace pbn::canopen
