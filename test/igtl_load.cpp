// pbn-igtl's load case (test/e2e/igtl_load.py): this process publishes needle shapes on LCM at a
// fixed rate, as pbn-controller does, each with a PBN_CONTROLLER command before it, and N clients
// built from the OpenIGTLink library (one thread each) receive what pbn-igtl makes of them. Every
// message's age is its arrival (wall clock) minus its header's time stamp, which is the shape's
// utime: the time from the shape's publication on LCM to the client's socket.
//
//   igtl_load PORT LCM_URL SECONDS CLIENTS RATE_HZ OUT.json [POINTS]
// The shapes are a 120 mm needle of POINTS points (default 481, one per 0.25 mm cell of the
// follow-the-leader memory: 15 times the 32 that pbn-controller publishes), all of one size, so
// that the messages do not grow during the run. Exit 0 when every client received every shape's
// TRANSFORM, POLYDATA and STRING with a good CRC-64; OUT.json has the figures either way.
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <igtlClientSocket.h>
#include <igtlMessageHeader.h>
#include <igtlPolyDataMessage.h>
#include <igtlStringMessage.h>
#include <igtlTransformMessage.h>

#include "igtl_client.hpp"
#include "pbn/controller_state_t.hpp"
#include "pbn/json_writer.hpp"
#include "pbn/needle_shape_t.hpp"

namespace {
using pbn::test::quantile;
using pbn::test::wall_us;

struct ClientResult {
  long transforms = 0, needles = 0, loops = 0, others = 0, bad = 0;
  std::vector<double> transform_age_ms;
  double max_age_ms = 0;  // over every message
  bool connected = false;
};

// igtl::Socket::Connect resolves the host with gethostbyname, whose result lives in one static
// buffer: the client threads connect one at a time (concurrent connects crashed igtl_load with
// SIGSEGV half a second in, once in a clean-clone run).
std::mutex connect_mutex;

int connect_once(igtl::ClientSocket& s, int port) {
  const std::lock_guard<std::mutex> hold(connect_mutex);
  return s.ConnectToServer("127.0.0.1", port);
}

void receive(int port, std::atomic<bool>& publishing, ClientResult& r) {
  igtl::ClientSocket::Pointer s = igtl::ClientSocket::New();
  for (int i = 0; i < 100 && connect_once(*s, port) != 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  r.connected = s->GetConnected();
  if (!r.connected) return;
  r.transform_age_ms.reserve(1u << 16);
  s->SetReceiveTimeout(2000);  // the end: two quiet seconds after the publisher stopped
  for (;;) {
    igtl::MessageHeader::Pointer h;
    std::string body;
    const pbn::test::Receipt got = pbn::test::receive_igtl(s, h, body);
    if (got == pbn::test::Receipt::kNoHeader && publishing) continue;  // a timeout while shapes still come: keep waiting
    if (got != pbn::test::Receipt::kMessage) break;
    const double now_ms = static_cast<double>(wall_us()) / 1000.0;
    igtl::TimeStamp::Pointer ts = igtl::TimeStamp::New();
    h->GetTimeStamp(ts);
    const double age_ms = now_ms - static_cast<double>(ts->GetTimeStampInNanoseconds()) / 1e6;
    const std::string type = h->GetDeviceType(), device = h->GetDeviceName();
    bool ok = true;
    if (type == "TRANSFORM" && device == "pbn_tip") {
      pbn::test::unpack_igtl<igtl::TransformMessage>(h, body, ok);
      ++r.transforms;
      r.transform_age_ms.push_back(age_ms);
    } else if (type == "POLYDATA" && device == "pbn_needle") {
      pbn::test::unpack_igtl<igtl::PolyDataMessage>(h, body, ok);
      ++r.needles;
    } else if (type == "STRING" && device == "pbn_loop") {
      pbn::test::unpack_igtl<igtl::StringMessage>(h, body, ok);
      ++r.loops;
    } else {
      ++r.others;
      continue;  // the path on connect: sent before this run's shapes, not aged
    }
    if (!ok) ++r.bad;
    r.max_age_ms = std::max(r.max_age_ms, age_ms);
  }
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 7 && argc != 8) {
    std::fprintf(stderr, "usage: igtl_load PORT LCM_URL SECONDS CLIENTS RATE_HZ OUT.json [POINTS]\n");
    return 2;
  }
  const int port = std::atoi(argv[1]), clients = std::atoi(argv[4]);
  const double seconds = std::atof(argv[3]), rate_hz = std::atof(argv[5]);
  const int n_points = argc == 8 ? std::atoi(argv[7]) : 481;
  if (clients < 1 || clients > 64 || rate_hz <= 0 || rate_hz > 1000 || seconds <= 0 || n_points < 2 || n_points > 4801) {
    std::fprintf(stderr, "igtl_load: CLIENTS in [1, 64], RATE_HZ in (0, 1000], SECONDS > 0, POINTS in [2, 4801]\n");
    return 2;
  }
  lcm::LCM bus(argv[2]);
  if (!bus.good()) {
    std::fprintf(stderr, "igtl_load: cannot open LCM at %s\n", argv[2]);
    return 2;
  }
  // The library's object factory initialises itself, unguarded, on its first New(): done here,
  // before the client threads, so that they do not race on it (LeakSanitizer saw the list one
  // of them lost).
  (void)igtl::MessageHeader::New();
  std::atomic<bool> publishing{true};
  std::vector<ClientResult> results(static_cast<std::size_t>(clients));
  std::vector<std::thread> threads;
  for (ClientResult& r : results) threads.emplace_back(receive, port, std::ref(publishing), std::ref(r));
  std::this_thread::sleep_for(std::chrono::seconds(1));  // every client accepted before the first shape

  pbn::needle_shape_t shape{};
  shape.valid = true;
  shape.num_points = n_points;
  shape.points_m.assign(static_cast<std::size_t>(n_points), std::vector<double>(3, 0.0));
  const double spacing_m = 0.12 / (n_points - 1);
  pbn::controller_state_t cmd{};
  cmd.kind = pbn::controller_state_t::KIND_COMMAND;
  cmd.state = "inserting";
  const double radius_m = 0.5;  // a constant-curvature needle, 2 1/m
  const auto period = std::chrono::duration<double>(1.0 / rate_hz);
  const auto t0 = std::chrono::steady_clock::now();
  long published = 0;
  double worst_publish_ms = 0;
  for (auto next = t0; std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(seconds);
       next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period)) {
    std::this_thread::sleep_until(next);
    const auto p0 = std::chrono::steady_clock::now();
    const double t = std::chrono::duration<double>(p0 - t0).count();
    cmd.utime = wall_us();
    cmd.t_s = t;
    cmd.cd_per_m[0] = 2.0 * std::cos(t);
    cmd.cd_per_m[1] = 2.0 * std::sin(t);
    cmd.c_meas_per_m[0] = cmd.cd_per_m[0] + 0.1;
    cmd.c_meas_per_m[1] = cmd.cd_per_m[1] - 0.1;
    bus.publish("PBN_CONTROLLER", &cmd);
    shape.utime = wall_us();
    shape.t_s = t;
    for (int i = 0; i < n_points; ++i) {
      const double s = spacing_m * i, a = s / radius_m;
      shape.points_m[static_cast<std::size_t>(i)] = {radius_m * std::sin(a), 0.0, radius_m * (1.0 - std::cos(a)) + 1e-6 * t};
    }
    const double a = 0.12 / radius_m;
    shape.tip_position_m[0] = radius_m * std::sin(a);
    shape.tip_position_m[1] = 0.0;
    shape.tip_position_m[2] = radius_m * (1.0 - std::cos(a)) + 1e-6 * t;
    const double r[9] = {std::cos(a), 0, -std::sin(a), 0, 1, 0, std::sin(a), 0, std::cos(a)};
    std::copy(r, r + 9, shape.tip_rotation);
    shape.tip_depth_m = 0.12;
    shape.e_pos_m = 1e-4;
    bus.publish("PBN_NEEDLE_SHAPE", &shape);
    ++published;
    worst_publish_ms = std::max(worst_publish_ms, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - p0).count());
  }
  publishing = false;
  for (std::thread& t : threads) t.join();

  std::vector<double> ages;
  long bad = 0, missing = 0, unconnected = 0;
  double max_age = 0;
  for (const ClientResult& r : results) {
    ages.insert(ages.end(), r.transform_age_ms.begin(), r.transform_age_ms.end());
    bad += r.bad;
    max_age = std::max(max_age, r.max_age_ms);
    if (!r.connected) ++unconnected;
    missing += (published - r.transforms) + (published - r.needles) + (published - r.loops);
  }
  std::sort(ages.begin(), ages.end());
  pbn::JsonWriter w;
  w.begin_object()
      .integer("clients", clients)
      .integer("points", n_points)
      .number("rate_hz", rate_hz)
      .number("seconds", seconds)
      .integer("published", published)
      .number("worst_publish_ms", worst_publish_ms, 4)
      .integer("unconnected", unconnected)
      .integer("missing", missing)
      .integer("bad", bad)
      .integer("transforms_received", static_cast<long long>(ages.size()))
      .number("age_median_ms", quantile(ages, 0.5), 4)
      .number("age_p99_ms", quantile(ages, 0.99), 4)
      .number("age_p999_ms", quantile(ages, 0.999), 4)
      .number("transform_age_max_ms", ages.empty() ? -1.0 : ages.back(), 4)
      .number("message_age_max_ms", max_age, 4);
  w.begin_array("per_client");
  for (const ClientResult& r : results)
    w.begin_object()
        .integer("transforms", r.transforms)
        .integer("needles", r.needles)
        .integer("loops", r.loops)
        .integer("bad", r.bad)
        .number("max_age_ms", r.max_age_ms, 4)
        .end_object();
  w.end_array().end_object();
  std::ofstream(argv[6]) << w.str() << "\n";
  std::printf("%s\n", w.str().c_str());
  return (bad == 0 && missing == 0 && unconnected == 0) ? 0 : 1;
}
