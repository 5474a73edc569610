// CANopen on the wire and the master against simulated EPOS4 nodes over a real CAN-over-UDP
// bus on loopback (two sockets), stepped in physical time by the test.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <vector>

#include "pbn/can/udp_bus.hpp"
#include "pbn/canopen/codec.hpp"
#include "pbn/canopen/drive_network.hpp"
#include "pbn/canopen/simulated_drive.hpp"
#include "test_util.hpp"

using namespace pbn;
using namespace pbn::canopen;

TEST(CanopenCodec, ExpeditedSdoRoundTripsEverySize) {
  for (std::uint8_t size = 1; size <= 4; ++size) {
    const can::Frame rq = sdo_download_request(3, 0x607A, 0, 0xA1B2C3D4u, size);
    Sdo s;
    ASSERT_TRUE(decode_sdo(rq, 3, false, s));
    EXPECT_EQ(s.kind, SdoKind::kDownloadRequest);
    EXPECT_EQ(s.size, size);
    EXPECT_EQ(s.value, size == 4 ? 0xA1B2C3D4u : 0xA1B2C3D4u & ((1u << (8 * size)) - 1));
    const can::Frame rs = sdo_upload_response(3, 0x6041, 0, 0x0737, size);
    ASSERT_TRUE(decode_sdo(rs, 3, true, s));
    EXPECT_EQ(s.kind, SdoKind::kUploadResponse);
  }
  // The example trace of ../shared/docs/protocols.md: read the statusword of node 2.
  const can::Frame up = sdo_upload_request(2, 0x6041, 0);
  EXPECT_EQ(up.id, 0x602u);
  const std::uint8_t want[8] = {0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0};
  EXPECT_EQ(std::memcmp(up.data.data(), want, 8), 0);
  can::Frame resp;
  resp.id = 0x582;
  resp.len = 8;
  const std::uint8_t r[8] = {0x4B, 0x41, 0x60, 0x00, 0x37, 0x07, 0, 0};
  std::memcpy(resp.data.data(), r, 8);
  Sdo s;
  ASSERT_TRUE(decode_sdo(resp, 2, true, s));
  EXPECT_EQ(s.value, 0x0737u);
  EXPECT_EQ(s.size, 2);
  EXPECT_FALSE(decode_sdo(resp, 3, true, s)) << "another node's answer";
  ASSERT_TRUE(decode_sdo(sdo_abort(2, 0x607D, 1, abort_code::kValueRange, true), 2, true, s));
  EXPECT_EQ(s.kind, SdoKind::kAbort);
  EXPECT_STREQ(sdo_abort_text(s.value), "invalid value for parameter (download only)");
}

TEST(CanopenCodec, StatuswordsOfTheRealEposTraceDecode) {
  EXPECT_EQ(decode_statusword(0x0740), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(decode_statusword(0x0721), DriveState::kReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0723), DriveState::kSwitchedOn);
  EXPECT_EQ(decode_statusword(0x0737), DriveState::kOperationEnabled);
  EXPECT_EQ(decode_statusword(0x0717), DriveState::kQuickStopActive);
  EXPECT_EQ(decode_statusword(0x0708), DriveState::kFault);
  EXPECT_EQ(decode_statusword(0x070F), DriveState::kFaultReactionActive);
}

TEST(CanopenCodec, EmcyHeartbeatNmtAndPdosDecodeOnlyTheirOwnFrames) {
  Emcy e;
  e.code = 0x8611;
  e.reg = 0x21;
  std::uint8_t node = 0;
  Emcy d;
  ASSERT_TRUE(decode_emcy(emcy(5, e), node, d));
  EXPECT_EQ(node, 5);
  EXPECT_EQ(d.code, 0x8611);
  EXPECT_STREQ(emcy_text(d.code), "following error");
  NmtState ns;
  ASSERT_TRUE(decode_heartbeat(heartbeat(7, NmtState::kOperational), node, ns));
  EXPECT_EQ(ns, NmtState::kOperational);
  EXPECT_FALSE(decode_heartbeat(sync_frame(), node, ns));
  NmtCommand c;
  EXPECT_TRUE(decode_nmt(nmt(NmtCommand::kStart, 0), 9, c)) << "broadcast";
  EXPECT_FALSE(decode_nmt(nmt(NmtCommand::kStart, 8), 9, c));
  std::uint16_t cw = 0;
  std::int32_t tgt = 0;
  ASSERT_TRUE(decode_rpdo1(rpdo1(4, 0x000F, -123456), 4, cw, tgt));
  EXPECT_EQ(tgt, -123456);
  EXPECT_FALSE(decode_tpdo1(rpdo1(4, 0x000F, 1), 4, cw, tgt));
}

TEST(CanOverUdp, FramesRoundTripAndMalformedDatagramsAreRefused) {
  can::Frame f[3];
  f[0].id = 0x181, f[0].len = 6, f[0].data = {1, 2, 3, 4, 5, 6, 0, 0};
  f[1].id = 0x12345678, f[1].flags = can::Frame::kExtended, f[1].len = 8;
  f[2].id = can::err::kBusOff, f[2].flags = can::Frame::kError, f[2].len = 8;
  std::uint8_t buf[256];
  const std::size_t n = can::encode_udp_frames(f, 3, buf, sizeof buf);
  ASSERT_EQ(n, can::kUdpHeaderBytes + 3 * can::kUdpFrameBytes);
  can::Frame out[can::kUdpMaxFrames];
  ASSERT_EQ(can::decode_udp_frames(buf, n, out), 3);
  EXPECT_EQ(out[0].id, 0x181u);
  EXPECT_EQ(out[0].data[5], 6);
  EXPECT_EQ(out[1].flags, can::Frame::kExtended);
  EXPECT_TRUE(can::decode_error_frame(out[2]).state == can::BusState::kBusOff);
  EXPECT_EQ(can::decode_udp_frames(buf, n - 1, out), -1) << "length";
  buf[0] ^= 1;
  EXPECT_EQ(can::decode_udp_frames(buf, n, out), -1) << "magic";
  buf[0] ^= 1;
  buf[can::kUdpHeaderBytes + 4] = 9;
  EXPECT_EQ(can::decode_udp_frames(buf, n, out), -1) << "DLC 9";
}

namespace {
// Four simulated drives and the master on two UDP sockets; time advances by 1 ms per step.
struct Rig {
  std::unique_ptr<can::UdpBus> master_bus, drive_bus;
  std::vector<SimulatedDrive> drives;
  DriveNetwork net;
  MasterConfig mc;
  std::array<DriveConfig, kDrives> dc{};
  double t = 0.0, next_sync = 0.0;
  using Tweak = std::function<void(DriveConfig&, SimulatedDriveConfig&)>;
  explicit Rig(int port, bool csp_hw = true, Mode mode = Mode::kCyclicSynchronousPosition, const Tweak& tweak = nullptr)
      : master_bus(std::make_unique<can::UdpBus>(port, "127.0.0.1", port + 1)),
        drive_bus(std::make_unique<can::UdpBus>(port + 1, "127.0.0.1", port)) {
    for (int i = 0; i < kDrives; ++i) {
      SimulatedDriveConfig s;
      s.node_id = i + 1;
      s.supports_csp = csp_hw;
      dc[static_cast<std::size_t>(i)].node_id = i + 1;
      dc[static_cast<std::size_t>(i)].mode = mode;
      if (tweak) tweak(dc[static_cast<std::size_t>(i)], s);
      drives.emplace_back(s);
    }
    net.configure(mc, dc, *master_bus);
    for (auto& d : drives) d.power_on(0.0);
    net.begin(0.0);
  }
  void step() {
    t += 1e-3;
    can::Frame f;
    while (drive_bus->receive(f))
      for (auto& d : drives) d.on_frame(f, t, *drive_bus);
    for (auto& d : drives) d.step(t, 1e-3, *drive_bus);
    net.poll(t);
    if (t >= next_sync) {
      net.cycle(t);
      next_sync += mc.sync_period_s;
    }
  }
  bool run_until(const std::function<bool()>& done, double max_s) {
    const double end = t + max_s;
    while (t < end) {
      step();
      if (done()) return true;
    }
    return false;
  }
};
}  // namespace

TEST(DriveMaster, BootsFourDrivesToOperationEnabledAndFollowsCspTargets) {
  Rig rig(27500);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0)) << rig.net.link(0).status().describe();
  EXPECT_LT(rig.t, 0.5) << "NMT reset communication gets a prompt boot-up";
  for (const auto& d : rig.drives) {
    EXPECT_EQ(d.state(), DriveState::kOperationEnabled);
    EXPECT_EQ(d.mode(), 8);
  }
  const double inc_per_m = rig.dc[0].units.increments_per_m();
  for (int k = 1; k <= 20; ++k) {  // a 2 mm ramp at 10 mm/s, as the controller streams it
    rig.net.link(1).set_target(0.0001 * k);
    rig.run_until([] { return false; }, 0.01);
  }
  rig.run_until([] { return false; }, 0.5);
  EXPECT_NEAR(rig.drives[1].position_inc() / inc_per_m, 0.002, 2e-6);
  EXPECT_NEAR(rig.net.link(1).status().position_m, 0.002, 2e-6) << "TPDO feedback, quantised";
  EXPECT_NEAR(rig.drives[0].position_inc(), 0.0, 1.0) << "the others stay";
}

TEST(DriveMaster, AnEpos2InProfilePositionModeFollowsThroughTheSetpointHandshake) {
  Rig rig(27510, false, Mode::kProfilePosition);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0)) << rig.net.link(0).status().describe();
  EXPECT_EQ(rig.drives[2].mode(), 1);
  for (int k = 1; k <= 5; ++k) {
    rig.net.link(2).set_target(0.0005 * k);
    rig.run_until([] { return false; }, 0.3);
  }
  EXPECT_NEAR(rig.drives[2].position_inc() / rig.dc[2].units.increments_per_m(), 0.0025, 2e-6);
}

TEST(DriveMaster, CspOnAnEpos2IsRefusedNamingTheNodeAndTheObject) {
  Rig rig(27520, false, Mode::kCyclicSynchronousPosition);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.any_fault(); }, 3.0));
  const DriveStatus& s = rig.net.link(rig.net.first_fault()).status();
  EXPECT_EQ(s.fault, DriveFault::kModeUnsupported);
  EXPECT_EQ(s.phase, LinkPhase::kFailed);
  EXPECT_NE(s.describe().find("node 1"), std::string::npos) << s.describe();
  EXPECT_NE(s.describe().find("0x6502"), std::string::npos) << s.describe();
}

TEST(DriveMaster, ASilentDriveFailsTheBootWithTheStepAndTheAttempts) {
  Rig rig(27530);
  rig.drives[3].set_silent(true);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.link(3).status().phase == LinkPhase::kFailed; }, 10.0));
  const std::string m = rig.net.link(3).status().describe();
  EXPECT_NE(m.find("node 4: boot"), std::string::npos) << m;
  EXPECT_NE(m.find("3 attempts"), std::string::npos) << m;
}

TEST(DriveMaster, HeartbeatLossEmcyAndQuickStopEndInAStoppedDrive) {
  Rig rig(27540);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0));
  for (int k = 1; k <= 20; ++k) {  // moving at 5 mm/s
    for (int i = 0; i < kDrives; ++i) rig.net.link(i).set_target(0.00005 * k);
    rig.run_until([] { return false; }, 0.01);
  }
  rig.drives[1].inject_fault(0x2310, false, rig.t, *rig.drive_bus);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.any_fault(); }, 0.05)) << "an EMCY within a cycle";
  EXPECT_EQ(rig.net.link(1).status().fault, DriveFault::kDriveFault);
  EXPECT_NE(std::string(rig.net.link(1).status().describe()).find("0x2310"), std::string::npos);
  rig.net.quick_stop_all();
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_safe(); }, 1.0));
  EXPECT_EQ(rig.drives[0].state(), DriveState::kQuickStopActive);
  EXPECT_EQ(rig.drives[0].velocity_inc_per_s(), 0.0);
  // Heartbeat: a drive that stops talking is noticed within 3 periods (or its TPDOs first).
  Rig b(27550);
  ASSERT_TRUE(b.run_until([&] { return b.net.all_operational(); }, 3.0));
  b.drives[2].set_silent(true);
  const double t0 = b.t;
  ASSERT_TRUE(b.run_until([&] { return b.net.link(2).status().phase == LinkPhase::kFault; }, 1.0));
  EXPECT_LE(b.t - t0, b.mc.heartbeat_loss_factor * b.mc.drive_heartbeat_s + 0.02);
}

TEST(DriveMaster, FaultResetIsAVerifiedRisingEdge) {
  Rig rig(27560);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0));
  rig.drives[0].inject_fault(0x4210, false, rig.t, *rig.drive_bus);  // transient
  ASSERT_TRUE(rig.run_until([&] { return rig.net.any_fault(); }, 0.1));
  EXPECT_EQ(rig.net.fault_reset_all(rig.t), 1);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.link(0).operational(); }, 2.0)) << rig.net.link(0).status().describe();
  // A persistent fault: the reset is refused by the drive and reported.
  rig.drives[0].inject_fault(0x7320, true, rig.t, *rig.drive_bus);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.any_fault(); }, 0.1));
  rig.net.fault_reset_all(rig.t);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.link(0).status().fault == DriveFault::kResetFailed; }, 2.0));
  EXPECT_NE(std::string(rig.net.link(0).status().describe()).find("still set"), std::string::npos) << rig.net.link(0).status().describe();
}

TEST(DriveMaster, ADriveInItsOwnFaultIsReleasedKeepingItAndAnEmcyBeforeTheNextBootUpIsNotTheNextSessionsFault) {
  // Found against CANopenNode (test/cia402_device): a faulted drive left with its heartbeat
  // consumer on faulted again when the master stopped, and that EMCY, arriving while the next
  // session booted, failed it.
  Rig rig(27596);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0));
  rig.drives[1].inject_fault(0x4210, false, rig.t, *rig.drive_bus);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.any_fault(); }, 0.1));
  rig.net.quick_stop_all();
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_safe(); }, 1.0));
  EXPECT_EQ(rig.net.release_all(rig.t), kDrives) << "the faulted drive too";
  ASSERT_TRUE(rig.run_until([&] { return !rig.net.releasing(); }, 2.0));
  EXPECT_EQ(rig.net.released_count(), kDrives) << rig.net.link(1).status().describe();
  EXPECT_EQ(rig.net.link(1).status().fault, DriveFault::kDriveFault) << "it keeps its fault";
  EXPECT_EQ(rig.drives[1].consumer_heartbeat(), 0u);
  // The master gone for a second: no drive faults again.
  for (int k = 0; k < 1000; ++k) {
    rig.t += 1e-3;
    can::Frame f;
    while (rig.drive_bus->receive(f))
      for (auto& d : rig.drives) d.on_frame(f, rig.t, *rig.drive_bus);
    for (auto& d : rig.drives) d.step(rig.t, 1e-3, *rig.drive_bus);
  }
  EXPECT_EQ(rig.drives[1].fault_code(), 0x4210) << "its own fault, no heartbeat error on top";
  EXPECT_EQ(rig.drives[0].state(), DriveState::kSwitchOnDisabled);
  // The next session: an EMCY left from before the NMT reset is kept, not a fault; the enable
  // sequence resets drive 2's fault and every drive comes up.
  rig.net.begin(rig.t);
  rig.net.poll(rig.t);
  (void)rig.drive_bus->send(emcy(3, Emcy{0x8130, 0x11}));
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0)) << rig.net.link(2).status().describe();
  EXPECT_EQ(rig.net.link(2).status().last_emcy, 0x8130);
  EXPECT_EQ(rig.drives[1].state(), DriveState::kOperationEnabled);
}

TEST(DriveMaster, BusOffFaultsEveryDrive) {
  Rig rig(27570);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0));
  can::Frame e;
  e.flags = can::Frame::kError;
  e.id = can::err::kBusOff;
  e.len = 8;
  ASSERT_EQ(rig.drive_bus->send(e), can::SendStatus::kOk);
  rig.run_until([] { return false; }, 0.01);
  EXPECT_EQ(rig.master_bus->state(), can::BusState::kBusOff);
  for (int i = 0; i < kDrives; ++i) EXPECT_EQ(rig.net.link(i).status().fault, DriveFault::kBusOff);
}

TEST(DriveMaster, AStepBeyondTheFollowingWindowFaultsTheDrive) {
  Rig rig(27580);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0));
  rig.net.link(0).set_target(0.002);  // 2 mm at once: more than the 0.5 mm window
  ASSERT_TRUE(rig.run_until([&] { return rig.net.any_fault(); }, 0.1));
  EXPECT_EQ(rig.net.link(0).status().last_emcy, 0x8611);
}

TEST(DriveMaster, ADriveOfPolarityMinusOneCountsDownAsItsSegmentAdvances) {
  // A drive mounted the other way: its software limits are written swapped in increments (the
  // simulated EPOS4 refuses 0x607D:02 <= 0x607D:01, as a real one does) and a target of +2 mm
  // is -2 mm of increments, read back as +2 mm.
  Rig rig(27540);
  rig.dc[2].units.polarity = -1;
  rig.net.configure(rig.mc, rig.dc, *rig.master_bus);
  rig.net.begin(rig.t);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0)) << rig.net.link(2).status().describe();
  const double inc_per_m = rig.dc[2].units.increments_per_m();
  for (int k = 1; k <= 20; ++k) {
    rig.net.link(2).set_target(0.0001 * k);
    rig.run_until([] { return false; }, 0.01);
  }
  rig.run_until([] { return false; }, 0.5);
  EXPECT_NEAR(rig.drives[2].position_inc() / inc_per_m, -0.002, 2e-6) << "the drive counts down";
  EXPECT_NEAR(rig.net.link(2).status().position_m, 0.002, 2e-6) << "the segment advanced";
}

TEST(DriveMaster, AnEncoderOnTheLeadScrewCountsWithoutTheGearAndTooCoarseAUnitIsRefused) {
  ActuatorUnits u;
  u.counts_per_turn = 1000;
  u.lead_m = 0.5e-3;
  u.encoder = EncoderLocation::kLeadScrew;
  EXPECT_DOUBLE_EQ(u.increments_per_m(), 4.0 * 1000 / 0.5e-3) << "no gear ratio in the count";
  EXPECT_DOUBLE_EQ(u.to_rpm(5e-3), 5e-3 / 0.5e-3 * 19.0 * 60.0) << "the velocity objects stay in motor rpm";
  u.encoder = EncoderLocation::kMotor;
  EXPECT_DOUBLE_EQ(u.increments_per_m(), 4.0 * 1000 * 19.0 / 0.5e-3);
  DriveLink l;
  DriveConfig d;
  d.units.encoder = EncoderLocation::kLeadScrew;
  d.units.counts_per_turn = 1;
  d.units.lead_m = 10e-3;  // 0.4 increments per mm
  const std::string m = PBN_THROWN_MESSAGE(l.configure(d, MasterConfig{}));
  EXPECT_NE(m.find("1 mm of travel is 0.4 increments"), std::string::npos) << m;
  EXPECT_NE(m.find("drives.encoder_counts_per_turn"), std::string::npos) << m;
  d.units.counts_per_turn = 1000;
  d.units.polarity = 0;
  EXPECT_NE(PBN_THROWN_MESSAGE(l.configure(d, MasterConfig{})).find("drives.polarity must be 1 or -1"), std::string::npos);
}

TEST(DriveMaster, TheIdentityIsReadAndReportedAndAConfiguredMismatchIsRefused) {
  Rig rig(27550);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0)) << rig.net.link(0).status().describe();
  EXPECT_EQ(rig.net.link(0).status().vendor_id, 0x000000FBu) << "read and kept, though not checked";
  // The configuration names a device the bus does not have: refused before anything is written.
  Rig wrong(27560);
  wrong.dc[1].vendor_id = 0x00001234u;
  wrong.net.configure(wrong.mc, wrong.dc, *wrong.master_bus);
  wrong.net.begin(wrong.t);
  ASSERT_TRUE(wrong.run_until([&] { return wrong.net.any_fault(); }, 3.0));
  const DriveStatus& s = wrong.net.link(1).status();
  EXPECT_EQ(s.phase, LinkPhase::kFailed);
  EXPECT_NE(s.describe().find("node 2: configure: identity vendor-ID 0x1018:01: another vendor's device than drives.vendor_id "
                              "(read 0xFB, expected 0x1234)"),
            std::string::npos)
      << s.describe();
}

TEST(DriveMaster, BadConfigurationsNameTheKey) {
  DriveLink l;
  DriveConfig d;
  MasterConfig m;
  d.node_id = 0;
  EXPECT_THROW(l.configure(d, m), std::invalid_argument);
  d.node_id = 1;
  d.max_speed_mps = 1.0;
  try {
    l.configure(d, m);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("drives.max_speed_mm_s"), std::string::npos);
  }
}

// Homing (mode 6, docs/canopen.md): the counter reads 0 at home, so the software limits written
// in it are relative to home; a second run without a power cycle homes again where it stands.
TEST(DriveMaster, HomingOnTheCurrentPositionPutsTheLimitsRelativeToHomeRunAfterRun) {
  const double inc_per_m = DriveConfig{}.units.increments_per_m();
  Rig rig(27590, true, Mode::kCyclicSynchronousPosition,
          [&](DriveConfig&, SimulatedDriveConfig& s) { s.initial_position_inc = 0.030 * inc_per_m; });
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0)) << rig.net.link(0).status().describe();
  for (int i = 0; i < kDrives; ++i) {
    EXPECT_TRUE(rig.drives[static_cast<std::size_t>(i)].homed());
    EXPECT_EQ(rig.drives[static_cast<std::size_t>(i)].mode(), 8) << "back in CSP after homing";
    EXPECT_NEAR(rig.net.link(i).status().position_m, 0.0, 1e-6) << "the counter reads 0 at home";
    EXPECT_NEAR(rig.drives[static_cast<std::size_t>(i)].position_inc() / inc_per_m, 0.030, 1e-6) << "homing moved nothing";
  }
  // The 150 mm limit is 150 mm from home: 149 mm is reached, not clamped 30 mm early.
  auto ramp_to = [&](double to_m) {
    const double from = rig.net.link(0).status().target_m;
    for (int k = 1; k <= 400; ++k) {
      rig.net.link(0).set_target(from + (to_m - from) * k / 400.0);
      rig.run_until([] { return false; }, 0.01);
    }
    rig.run_until([] { return false; }, 0.3);
  };
  ramp_to(0.149);
  ASSERT_TRUE(rig.net.link(0).operational()) << rig.net.link(0).status().describe();
  EXPECT_NEAR(rig.net.link(0).status().position_m, 0.149, 1e-5);
  // A second run, the drives not power-cycled: the master starts again and homes where they are.
  rig.net.begin(rig.t);
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 3.0)) << rig.net.link(0).status().describe();
  EXPECT_NEAR(rig.net.link(0).status().position_m, 0.0, 1e-6) << "homed again at 179 mm physical";
  ramp_to(0.100);
  EXPECT_TRUE(rig.net.link(0).operational()) << rig.net.link(0).status().describe();
  EXPECT_NEAR(rig.drives[0].position_inc() / inc_per_m, 0.279, 1e-5) << "100 mm beyond the second home: no absolute limit at 150";
}

TEST(DriveMaster, HomingOnALimitSwitchMovesToItAndAMissingSwitchTimesOutNamingTheMethod) {
  const double inc_per_m = DriveConfig{}.units.increments_per_m();
  Rig rig(27592, true, Mode::kCyclicSynchronousPosition, [&](DriveConfig& d, SimulatedDriveConfig& s) {
    d.homing_method = homing::kNegativeLimitSwitch;
    d.homing_speed_mps = 4e-3;
    s.negative_switch_inc = -0.002 * inc_per_m;  // 2 mm behind where it powered up
  });
  ASSERT_TRUE(rig.run_until([&] { return rig.net.all_operational(); }, 5.0)) << rig.net.link(0).status().describe();
  EXPECT_NEAR(rig.drives[0].position_inc() / inc_per_m, -0.002, 1e-5) << "it went to the switch";
  EXPECT_NEAR(rig.net.link(0).status().position_m, 0.0, 1e-6) << "and counts from it";
  Rig none(27594, true, Mode::kCyclicSynchronousPosition, [&](DriveConfig& d, SimulatedDriveConfig&) {
    d.homing_method = homing::kPositiveLimitSwitch;  // no positive switch on these drives
    d.homing_timeout_s = 0.5;
  });
  ASSERT_TRUE(none.run_until([&] { return none.net.any_fault(); }, 5.0));
  const DriveStatus& st = none.net.link(none.net.first_fault()).status();
  EXPECT_EQ(st.fault, DriveFault::kHomingFailed);
  EXPECT_NE(st.describe().find("homing: method 18 not attained within 0.5 s (drives.homing_timeout_s"), std::string::npos) << st.describe();
}
