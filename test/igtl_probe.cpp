// An OpenIGTLink client built from the OpenIGTLink library (igtl::ClientSocket and its message
// classes; pbn's server code is not used), for test/e2e/igtl_e2e.py: it connects to pbn-igtl,
// receives while an LCM log is replayed into it, sends one POINT "pbn_target" and expects it back
// (through pbn-igtl, PBN_TARGET on LCM and pbn-igtl again), then checks every TRANSFORM "pbn_tip"
// and POLYDATA "pbn_needle" against the log's PBN_NEEDLE_SHAPE message of the same time stamp.
//
//   igtl_probe PORT LOG.lcmlog IGTL_CONFIG.toml OUT.json [live]
// live: connected while the bench runs (pbn-igtl on the bench's LCM), the log read once the run is
// over; the latency from each shape's time stamp (the controller's wall clock when it made it) to
// the TRANSFORM's arrival is measured, and no target is sent.
// Exit 0 when every check passes; the findings are in OUT.json either way.
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <igtlClientSocket.h>
#include <igtlMessageHeader.h>
#include <igtlPointMessage.h>
#include <igtlPolyDataMessage.h>
#include <igtlStatusMessage.h>
#include <igtlTransformMessage.h>

#include "igtl_client.hpp"
#include "pbn/igtl/igtl_server.hpp"  // load_igtl_config only: the registration the server was given
#include "pbn/json_writer.hpp"
#include "pbn/needle_shape_t.hpp"

namespace {
using Clock = std::chrono::steady_clock;

struct Shape {
  Eigen::Matrix4d pose_mm;
  double length_mm = 0;
};

using pbn::test::polyline_length;
using pbn::test::unpack_igtl;
}  // namespace

int main(int argc, char** argv) {
  if (argc != 5 && !(argc == 6 && std::string(argv[5]) == "live")) {
    std::fprintf(stderr, "usage: igtl_probe PORT LOG.lcmlog IGTL_CONFIG.toml OUT.json [live]\n");
    return 2;
  }
  const bool live = argc == 6;
  const int port = std::atoi(argv[1]);
  const Eigen::Matrix4d reg = pbn::igtlink::load_igtl_config(argv[3]).registration_mm;
  igtl::ClientSocket::Pointer s = igtl::ClientSocket::New();
  for (int i = 0; i < 100 && s->ConnectToServer("127.0.0.1", port) != 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  s->SetReceiveTimeout(live ? 30000 : 3000);  // the end: three quiet seconds (live: the bench's boot first)
  std::map<std::string, int> count;
  std::vector<std::pair<std::int64_t, Eigen::Matrix4f>> transforms;
  std::vector<std::pair<std::int64_t, double>> needles;
  std::vector<int> needle_points;
  int path_points = 0, bad_crc = 0, status_faults = 0;
  bool target_sent = false, target_back = false;
  const float sent[3] = {12.5f, -7.25f, 80.0f};  // RAS [mm]
  std::vector<double> latency_ms;
  const auto t0 = Clock::now();
  while (Clock::now() - t0 < std::chrono::seconds(120)) {
    igtl::MessageHeader::Pointer h;
    std::string body;
    if (pbn::test::receive_igtl(s, h, body) != pbn::test::Receipt::kMessage) break;
    const std::string type = h->GetDeviceType(), device = h->GetDeviceName();
    ++count[type + " " + device];
    igtl::TimeStamp::Pointer ts = igtl::TimeStamp::New();
    h->GetTimeStamp(ts);
    const auto utime = static_cast<std::int64_t>(std::llround(static_cast<double>(ts->GetTimeStampInNanoseconds()) / 1000.0));
    bool ok = true;
    if (type == "TRANSFORM" && device == "pbn_tip") {
      latency_ms.push_back(static_cast<double>(pbn::test::wall_us() - utime) / 1000.0);
      s->SetReceiveTimeout(3000);
      igtl::TransformMessage::Pointer m = unpack_igtl<igtl::TransformMessage>(h, body, ok);
      igtl::Matrix4x4 a;
      m->GetMatrix(a);
      Eigen::Matrix4f f;
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) f(i, j) = a[i][j];
      transforms.emplace_back(utime, f);
      if (!target_sent && !live) {
        igtl::PointMessage::Pointer p = igtl::PointMessage::New();
        p->SetDeviceName("pbn_target");
        igtl::PointElement::Pointer e = igtl::PointElement::New();
        e->SetName("slicer");
        e->SetPosition(sent[0], sent[1], sent[2]);
        p->AddPointElement(e);
        p->Pack();
        s->Send(p->GetPackPointer(), p->GetPackSize());
        target_sent = true;
      }
    } else if (type == "POLYDATA") {
      igtl::PolyDataMessage::Pointer m = unpack_igtl<igtl::PolyDataMessage>(h, body, ok);
      if (device == "pbn_path") path_points = m->GetPoints()->GetNumberOfPoints();
      if (device == "pbn_needle") {
        needles.emplace_back(utime, polyline_length(m->GetPoints()));
        needle_points.push_back(m->GetPoints()->GetNumberOfPoints());
      }
    } else if (type == "POINT" && device == "pbn_target") {
      igtl::PointMessage::Pointer m = unpack_igtl<igtl::PointMessage>(h, body, ok);
      igtl::PointElement::Pointer e;
      m->GetPointElement(0, e);
      igtlFloat32 q[3];
      e->GetPosition(q);
      if (target_sent && std::abs(q[0] - sent[0]) < 1e-3f && std::abs(q[1] - sent[1]) < 1e-3f && std::abs(q[2] - sent[2]) < 1e-3f)
        target_back = true;
    } else if (type == "STATUS") {
      igtl::StatusMessage::Pointer m = unpack_igtl<igtl::StatusMessage>(h, body, ok);
      if (m->GetCode() != igtl::StatusMessage::STATUS_OK) ++status_faults;
    }
    if (!ok) ++bad_crc;
  }
  // The log's shapes, by time stamp.
  std::map<std::int64_t, Shape> log;
  lcm::LogFile f(argv[2], "r");
  for (const lcm::LogEvent* ev = f.readNextEvent(); ev != nullptr; ev = f.readNextEvent()) {
    if (ev->channel != "PBN_NEEDLE_SHAPE") continue;
    pbn::needle_shape_t m;
    if (m.decode(ev->data, 0, ev->datalen) < 0 || !m.valid) continue;
    Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) pose(i, j) = m.tip_rotation[3 * i + j];
      pose(i, 3) = m.tip_position_m[i] * 1e3;
    }
    Shape sh;
    sh.pose_mm = reg * pose;
    Eigen::Vector3f prev;
    for (int i = 0; i < m.num_points; ++i) {
      const Eigen::Vector4d p(m.points_m[i][0] * 1e3, m.points_m[i][1] * 1e3, m.points_m[i][2] * 1e3, 1.0);
      const Eigen::Vector3f q = (reg * p).head<3>().cast<float>();
      if (i > 0) sh.length_mm += static_cast<double>((q - prev).norm());
      prev = q;
    }
    log[m.utime] = sh;
  }
  double worst_pose_mm = 0, worst_length_mm = 0;
  int unmatched = 0;
  for (const auto& [utime, m] : transforms) {
    const auto it = log.find(utime);
    if (it == log.end()) {
      ++unmatched;
      continue;
    }
    const Eigen::Matrix4f expected = it->second.pose_mm.cast<float>();
    worst_pose_mm = std::max(worst_pose_mm, static_cast<double>((m.col(3) - expected.col(3)).cwiseAbs().maxCoeff()));
  }
  for (const auto& [utime, len] : needles) {
    const auto it = log.find(utime);
    if (it == log.end()) {
      ++unmatched;
      continue;
    }
    worst_length_mm = std::max(worst_length_mm, std::abs(len - it->second.length_mm));
  }
  std::vector<std::string> fails;
  if (transforms.size() < 20) fails.push_back("only " + std::to_string(transforms.size()) + " TRANSFORM pbn_tip received");
  if (needles.size() != transforms.size()) fails.push_back("a POLYDATA pbn_needle per TRANSFORM expected");
  if (unmatched > 0) fails.push_back(std::to_string(unmatched) + " messages whose time stamp is no shape of the log");
  if (worst_pose_mm > 1e-6) fails.push_back("a tip position differs from the log's by " + std::to_string(worst_pose_mm) + " mm");
  if (worst_length_mm > 1e-3) fails.push_back("a needle's length differs from the log's by " + std::to_string(worst_length_mm) + " mm");
  if (path_points < 100) fails.push_back("the path on connect had " + std::to_string(path_points) + " points");
  if (bad_crc > 0) fails.push_back(std::to_string(bad_crc) + " messages failed the library's CRC-64 or body check");
  if (!target_back && !live) fails.push_back("the POINT pbn_target sent did not come back through PBN_TARGET");
  pbn::JsonWriter w;
  w.begin_object()
      .integer("transforms", static_cast<long long>(transforms.size()))
      .integer("needles", static_cast<long long>(needles.size()))
      .integer("log_shapes", static_cast<long long>(log.size()))
      .integer("path_points", path_points)
      .integer("unmatched", unmatched)
      .number("worst_pose_mm", worst_pose_mm, 4)
      .number("worst_length_mm", worst_length_mm, 4)
      .integer("bad_crc", bad_crc)
      .integer("status_faults", status_faults)
      .boolean("target_round_trip", target_back);
  if (live && !latency_ms.empty()) {
    std::sort(latency_ms.begin(), latency_ms.end());
    using pbn::test::quantile;
    w.number("latency_median_ms", quantile(latency_ms, 0.5), 4)
        .number("latency_p99_ms", quantile(latency_ms, 0.99), 4)
        .number("latency_max_ms", latency_ms.back(), 4);
  }
  // What it decoded, for the comparison with the client written from the specification
  // (igtl_e2e.py): each tip's matrix (float32, 9 digits: exact) and each needle's points.
  w.begin_array("tips");
  for (const auto& [utime, m] : transforms) {
    w.begin_array().integer(nullptr, utime);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 4; ++j) w.number(nullptr, static_cast<double>(m(i, j)), 9);
    w.end_array();
  }
  w.end_array().begin_array("needle_points");
  for (const int n : needle_points) w.integer(nullptr, n);
  w.end_array();
  w.begin_array("counts");
  for (const auto& [k, v] : count) w.begin_object().string("message", k).integer("n", v).end_object();
  w.end_array();
  w.begin_array("fails");
  for (const std::string& x : fails) w.string(nullptr, x);
  w.end_array().end_object();
  std::ofstream(argv[4]) << w.str() << "\n";
  std::printf("%s\n", w.str().c_str());
  return fails.empty() ? 0 : 1;
}
