// pbn-igtl's server (IgtlServer) against clients built from the OpenIGTLink library itself
// (igtl::ClientSocket and its message classes, not pbn's code), over real TCP on loopback. The
// server is serviced from the test's own thread between the client's steps.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>

#include <igtlClientSocket.h>
#include <igtlMessageHeader.h>
#include <igtlPointMessage.h>
#include <igtlPolyDataMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_header.h>

#include "pbn/config/config_error.hpp"
#include "igtl_client.hpp"
#include "pbn/igtl/igtl_server.hpp"

namespace pbn {
namespace {

using igtlink::IgtlConfig;
using igtlink::IgtlServer;

// 90 deg about z, then (10, -20, 30) mm: RAS from the needle's start frame.
Eigen::Matrix4d registration() {
  Eigen::Matrix4d m;
  m << 0, -1, 0, 10, 1, 0, 0, -20, 0, 0, 1, 30, 0, 0, 0, 1;
  return m;
}

struct Rig {
  IgtlServer server;
  explicit Rig(const IgtlConfig& c = [] {
    IgtlConfig c;
    c.port = 0;  // any free port
    c.registration_mm = registration();
    return c;
  }()) {
    server.open(c);
  }
  void serve(int passes = 5) {
    for (int i = 0; i < passes; ++i) server.service(10);
  }
  igtl::ClientSocket::Pointer connect() {
    igtl::ClientSocket::Pointer s = igtl::ClientSocket::New();
    if (s->ConnectToServer("127.0.0.1", server.port()) != 0) throw std::runtime_error("connect failed");
    s->SetReceiveTimeout(2000);
    serve();
    return s;
  }
};

// One whole message from the socket: its header and body, the CRC checked by the library.
struct Received {
  igtl::MessageHeader::Pointer header;
  std::string body;
  std::string type() const { return header->GetDeviceType(); }
  std::string device() const { return header->GetDeviceName(); }
};
Received receive(igtl::ClientSocket::Pointer& s) {
  Received r;
  const test::Receipt got = test::receive_igtl(s, r.header, r.body);
  if (got == test::Receipt::kNoHeader) throw std::runtime_error("no header");
  if (got == test::Receipt::kShortBody) throw std::runtime_error("short body");
  return r;
}
template <class M>
typename M::Pointer unpack(const Received& r) {
  bool ok = false;
  typename M::Pointer m = test::unpack_igtl<M>(r.header, r.body, ok);
  EXPECT_TRUE(ok) << r.type() << " " << r.device() << ": the CRC-64 or the body";
  return m;
}
using test::polyline_length;
std::string packed(igtl::MessageBase& m) {
  m.Pack();
  return std::string(static_cast<const char*>(m.GetPackPointer()), static_cast<std::size_t>(m.GetPackSize()));
}
std::string target_point(const char* device, float x, float y, float z) {
  igtl::PointMessage::Pointer m = igtl::PointMessage::New();
  m->SetDeviceName(device);
  igtl::PointElement::Pointer e = igtl::PointElement::New();
  e->SetName("t");
  e->SetPosition(x, y, z);
  m->AddPointElement(e);
  return packed(*m);
}

TEST(Igtl, ALibraryClientGetsThePathOnConnectThenTheTipNeedleTargetAndStateInTheImageFrame) {
  Rig rig;
  std::vector<Eigen::Vector3d> path;
  for (int i = 0; i <= 100; ++i) path.emplace_back(0.0, 0.0, 1e-3 * i);  // 100 mm straight along z
  rig.server.set_path(path, 1'700'000'000'000'000);
  igtl::ClientSocket::Pointer c = rig.connect();

  Received p = receive(c);
  ASSERT_EQ(p.type(), "POLYDATA");
  ASSERT_EQ(p.device(), "pbn_path");
  igtl::PolyDataMessage::Pointer pm = unpack<igtl::PolyDataMessage>(p);
  ASSERT_EQ(pm->GetPoints()->GetNumberOfPoints(), 101);
  EXPECT_NEAR(polyline_length(pm->GetPoints()), 100.0, 1e-4);
  igtlFloat32 first[3];
  pm->GetPoints()->GetPoint(0, first);
  EXPECT_FLOAT_EQ(first[0], 10.0f);  // the start frame's origin in RAS
  EXPECT_FLOAT_EQ(first[1], -20.0f);
  EXPECT_FLOAT_EQ(first[2], 30.0f);
  ASSERT_EQ(pm->GetLines()->GetNumberOfCells(), 1u);

  // A tip 40 mm along z, bent about x; the needle a quarter circle of 5 points.
  Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
  pose.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
  pose.col(3).head<3>() = Eigen::Vector3d(0.001234567, -0.002, 0.040);
  std::vector<double> pts;
  for (int i = 0; i < 5; ++i) pts.insert(pts.end(), {0.0, 0.0, 0.01 * i});
  igtlink::NeedleShapeView s;
  s.utime_us = 1'700'000'000'123'456;
  s.tip_pose_m = pose;
  s.points_m = pts.data();
  s.num_points = 5;
  rig.server.send_shape(s);
  rig.server.send_target(Eigen::Vector3d(0.001, 0.002, 0.110), s.utime_us);
  rig.server.send_status(2, "drive-fault-and-a-long-code", "fault", "node 3: EMCY 0x4210", s.utime_us);
  rig.server.send_string("pbn_loop", R"({"depth_mm":40,"e_pos_mm":0.1})", s.utime_us);
  rig.serve();

  Received t = receive(c);
  ASSERT_EQ(t.type(), "TRANSFORM");
  ASSERT_EQ(t.device(), "pbn_tip");
  igtl::TransformMessage::Pointer tm = unpack<igtl::TransformMessage>(t);
  igtl::Matrix4x4 m;
  tm->GetMatrix(m);
  Eigen::Matrix4d pose_mm = pose;
  pose_mm.col(3).head<3>() *= 1e3;
  const Eigen::Matrix4d expected = registration() * pose_mm;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_EQ(m[i][j], static_cast<float>(expected(i, j))) << i << "," << j;  // float32 on the wire
  unsigned int sec = 0, frac = 0;
  t.header->GetTimeStamp(&sec, &frac);
  EXPECT_EQ(sec, 1'700'000'000u) << "the shape's time stamp";

  Received n = receive(c);
  ASSERT_EQ(n.device(), "pbn_needle");
  igtl::PolyDataMessage::Pointer nm = unpack<igtl::PolyDataMessage>(n);
  EXPECT_EQ(nm->GetPoints()->GetNumberOfPoints(), 5);
  EXPECT_NEAR(polyline_length(nm->GetPoints()), 40.0, 1e-4);

  Received q = receive(c);
  ASSERT_EQ(q.type(), "POINT");
  ASSERT_EQ(q.device(), "pbn_target");
  igtl::PointMessage::Pointer qm = unpack<igtl::PointMessage>(q);
  igtl::PointElement::Pointer e;
  qm->GetPointElement(0, e);
  igtlFloat32 xyz[3];
  e->GetPosition(xyz);
  EXPECT_FLOAT_EQ(xyz[0], 10.0f - 2.0f);
  EXPECT_FLOAT_EQ(xyz[1], -20.0f + 1.0f);
  EXPECT_FLOAT_EQ(xyz[2], 30.0f + 110.0f);

  Received st = receive(c);
  ASSERT_EQ(st.type(), "STATUS");
  ASSERT_EQ(st.device(), "pbn_state");
  igtl::StatusMessage::Pointer sm = unpack<igtl::StatusMessage>(st);
  EXPECT_EQ(sm->GetCode(), igtl::StatusMessage::STATUS_PANICK_MODE);
  EXPECT_EQ(std::string(sm->GetErrorName()), "drive-fault-and-a-l");  // 20 bytes with the NUL
  EXPECT_EQ(std::string(sm->GetStatusString()), "fault: node 3: EMCY 0x4210");

  Received str = receive(c);
  ASSERT_EQ(str.type(), "STRING");
  ASSERT_EQ(str.device(), "pbn_loop");
  igtl::StringMessage::Pointer strm = unpack<igtl::StringMessage>(str);
  EXPECT_EQ(strm->GetEncoding(), 3) << "US-ASCII";
  EXPECT_EQ(std::string(strm->GetString()), R"({"depth_mm":40,"e_pos_mm":0.1})");
  EXPECT_EQ(rig.server.counters().transforms, 1);
  EXPECT_EQ(rig.server.counters().strings, 1);
}

TEST(Igtl, APointOrATransformNamedPbnTargetFromAClientArrivesInTheStartFrame) {
  Rig rig;
  std::vector<Eigen::Vector3d> got;
  rig.server.on_target = [&](const Eigen::Vector3d& p) { got.push_back(p); };
  igtl::ClientSocket::Pointer c = rig.connect();
  const std::string point = target_point("pbn_target", 8.0f, -19.0f, 140.0f);  // RAS of (1, 2, 110) mm
  ASSERT_EQ(c->Send(point.data(), static_cast<int>(point.size())), 1);
  igtl::TransformMessage::Pointer t = igtl::TransformMessage::New();
  t->SetDeviceName("pbn_target");
  igtl::Matrix4x4 m;
  igtl::IdentityMatrix(m);
  m[0][3] = 10.0f, m[1][3] = -20.0f, m[2][3] = 35.0f;  // RAS of (0, 0, 5) mm
  t->SetMatrix(m);
  const std::string tb = packed(*t);
  ASSERT_EQ(c->Send(tb.data(), static_cast<int>(tb.size())), 1);
  rig.serve();
  ASSERT_EQ(got.size(), 2u);
  EXPECT_LT((got[0] - Eigen::Vector3d(0.001, 0.002, 0.110)).norm(), 1e-9);
  EXPECT_LT((got[1] - Eigen::Vector3d(0.0, 0.0, 0.005)).norm(), 1e-9);
  EXPECT_EQ(rig.server.counters().targets_received, 2);
}

TEST(Igtl, BadIncomingMessagesAreRefusedAndCountedAndTheServerServesOn) {
  Rig rig;
  int targets = 0;
  rig.server.on_target = [&](const Eigen::Vector3d&) { ++targets; };
  igtl::ClientSocket::Pointer c = rig.connect();
  std::string bad_crc = target_point("pbn_target", 1, 2, 3);
  bad_crc[bad_crc.size() - 10] ^= 0x5A;  // a body byte: the CRC-64 no longer matches
  igtl::StringMessage::Pointer text = igtl::StringMessage::New();
  text->SetDeviceName("pbn_target");
  text->SetString("not a target");
  const std::string other_type = packed(*text), other_device = target_point("somebody_else", 1, 2, 3),
                    good = target_point("pbn_target", 10, -20, 30);
  for (const std::string& m : {bad_crc, other_type, other_device, good}) ASSERT_EQ(c->Send(m.data(), static_cast<int>(m.size())), 1);
  rig.serve();
  const igtlink::IgtlCounters& n = rig.server.counters();
  EXPECT_EQ(n.received, 4);
  EXPECT_EQ(n.refused_crc, 1);
  EXPECT_EQ(n.refused_type, 1);
  EXPECT_EQ(n.refused_device, 1);
  EXPECT_EQ(targets, 1) << "the good one after the bad ones";

  // A body size beyond the bound: that connection is closed, the next client is served.
  std::string huge = target_point("pbn_target", 1, 2, 3);
  for (int i = 0; i < 8; ++i) huge[42 + i] = static_cast<char>(i == 2 ? 0x01 : 0x00);  // body size 2^40, big-endian
  ASSERT_EQ(c->Send(huge.data(), static_cast<int>(huge.size())), 1);
  rig.serve();
  EXPECT_EQ(n.refused_size, 1);
  EXPECT_EQ(rig.server.clients(), 0);
  igtl::ClientSocket::Pointer d = rig.connect();
  rig.server.send_target(Eigen::Vector3d::Zero(), 0);
  rig.serve();
  EXPECT_EQ(receive(d).device(), "pbn_target");
}

TEST(Igtl, AClientGoneMidMessageIsDroppedAndAReconnectGetsThePathAgain) {
  Rig rig;
  rig.server.set_path({Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 0.01)}, 0);
  igtl::ClientSocket::Pointer a = rig.connect(), b = rig.connect();
  EXPECT_EQ(receive(a).device(), "pbn_path");
  EXPECT_EQ(receive(b).device(), "pbn_path");
  const std::string half = target_point("pbn_target", 1, 2, 3).substr(0, IGTL_HEADER_SIZE + 4);
  ASSERT_EQ(a->Send(half.data(), static_cast<int>(half.size())), 1);
  a->CloseSocket();
  rig.serve();
  EXPECT_EQ(rig.server.clients(), 1);
  EXPECT_EQ(rig.server.counters().received, 0) << "half a message is no message";
  rig.server.send_target(Eigen::Vector3d::Zero(), 0);
  rig.serve();
  EXPECT_EQ(receive(b).device(), "pbn_target");
  igtl::ClientSocket::Pointer again = rig.connect();
  EXPECT_EQ(receive(again).device(), "pbn_path");
  EXPECT_EQ(rig.server.counters().clients_accepted, 3);
}

TEST(Igtl, ARegistrationThatIsNotRigidOrAKeyOutOfRangeNamesTheKey) {
  Eigen::Matrix4d scaled = registration();
  scaled(0, 0) = 1.01;
  try {
    igtlink::validate_registration(scaled, "igtl.registration");
    FAIL() << "a scaled registration was taken";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("igtl.registration: the rotation must be orthonormal"), std::string::npos) << e.what();
  }
  const std::string file = ::testing::TempDir() + "igtl-bad.toml";
  std::ofstream(file) << "[igtl]\nport = 70000\n";
  try {
    (void)igtlink::load_igtl_config(file);
    FAIL() << "port 70000 was taken";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("igtl.port = 70000 is out of range: allowed [0, 65535]"), std::string::npos) << e.what();
  }
  std::ofstream(file) << "[igtl]\nregistration = [1, 0, 0, 5,  0, 0, -1, 0,  0, 1, 0, 0,  0, 0, 0, 1]\nmax_clients = 4\n";
  const IgtlConfig c = igtlink::load_igtl_config(file);
  EXPECT_EQ(c.max_clients, 4);
  EXPECT_EQ(c.registration_mm(0, 3), 5.0);
  EXPECT_EQ(c.registration_mm(1, 2), -1.0);
}

}  // namespace
}  // namespace pbn
