// pbn-igtl: pbn's LCM channels to OpenIGTLink clients (3D Slicer's OpenIGTLinkIF, PLUS, ...), and
// targets from them to the bench (docs/slicer.md). It reads what pbn-controller publishes, live or
// replayed (lcm-logplayer, pbn-controller --replay), so it never holds up the bench:
//   PBN_NEEDLE_SHAPE -> TRANSFORM "pbn_tip", POLYDATA "pbn_needle" and STRING "pbn_loop" (the
//                       tip's depth and error, with PBN_CONTROLLER's last curvature pair)
//   PBN_RUN_RECORD   -> POLYDATA "pbn_path" (the mission's reference path; or --scenario FILE)
//   PBN_TARGET       -> POINT "pbn_target"
//   PBN_EVENT        -> STATUS "pbn_state"
//   POINT/TRANSFORM "pbn_target" from a client -> PBN_TARGET (pbn-controller's target mode)
//
//   pbn-igtl [--config FILE] [--port N] [--lcm-url URL] [--scenario FILE] [--out DIR] [--max-s S] [--quiet]
#include <lcm/lcm-cpp.hpp>
#include <signal.h>
#include <sys/stat.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include "pbn/config/config_error.hpp"
#include "pbn/controller_state_t.hpp"
#include "pbn/config/scenario.hpp"
#include "pbn/igtl/igtl_server.hpp"
#include "pbn/json_writer.hpp"
#include "pbn/event_t.hpp"
#include "pbn/needle_shape_t.hpp"
#include "pbn/run_record_t.hpp"
#include "pbn/target_t.hpp"
#include "pbn/units.hpp"

namespace {
volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

std::int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

struct App {
  pbn::igtlink::IgtlServer server;
  lcm::LCM* lcm = nullptr;
  std::int64_t sequence = 0;
  long shapes = 0, paths = 0, published_targets = 0;
  std::vector<double> points;  // the shape's points, x y z each
  bool quiet = false;
  bool commanded = false;  // a low-level command has been seen
  double cd_per_m[2] = {0, 0}, c_per_m[2] = {0, 0};

  void path_from(const std::string& toml, const std::string& name, std::int64_t utime) {
    try {
      const pbn::Scenario s = pbn::parse_scenario(toml, name);
      if (s.target.enabled) return;  // target mode: no path to show
      const pbn::ReferencePath p = s.build_path();
      std::vector<Eigen::Vector3d> pts;
      for (std::size_t i = 0; i < p.size(); i += 4) pts.push_back(p.point(i));  // 0.2 mm at the default sampling
      if (p.size() > 0 && (p.size() - 1) % 4 != 0) pts.push_back(p.point(p.size() - 1));
      server.set_path(pts, utime);
      ++paths;
      if (!quiet) std::fprintf(stderr, "pbn-igtl: the reference path from %s, %zu points\n", name.c_str(), pts.size());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "pbn-igtl: no path from %s: %s\n", name.c_str(), e.what());
    }
  }

  static void on_shape(const lcm::ReceiveBuffer*, const std::string&, const pbn::needle_shape_t* m, App* a) {
    if (!m->valid) return;
    pbn::igtlink::NeedleShapeView s;
    s.utime_us = m->utime;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) s.tip_pose_m(i, j) = m->tip_rotation[3 * i + j];
      s.tip_pose_m(i, 3) = m->tip_position_m[i];
    }
    a->points.clear();  // lcm-gen's points_m is a vector of rows, not one block
    for (const std::vector<double>& p : m->points_m) a->points.insert(a->points.end(), p.begin(), p.begin() + 3);
    s.points_m = a->points.data();
    s.num_points = static_cast<int>(a->points.size() / 3);
    a->server.send_shape(s);
    a->server.send_string("pbn_loop", a->loop_text(*m), m->utime);
    ++a->shapes;
  }
  // STRING "pbn_loop" (docs/slicer.md): depth and reconstructed error in mm, curvatures in 1/m.
  std::string loop_text(const pbn::needle_shape_t& m) const {
    pbn::JsonWriter w;
    w.begin_object()
        .number("t_s", m.t_s, 9)
        .number("depth_mm", pbn::units::m_to_mm(m.tip_depth_m), 7)
        .number("e_pos_mm", pbn::units::m_to_mm(m.e_pos_m), 6)
        .begin_array("tip_curvature_per_m")
        .number(nullptr, m.tip_curvature_per_m[0])
        .number(nullptr, m.tip_curvature_per_m[1])
        .end_array();
    if (commanded) {
      w.begin_array("cd_per_m").number(nullptr, cd_per_m[0]).number(nullptr, cd_per_m[1]).end_array();
      w.begin_array("c_per_m").number(nullptr, c_per_m[0]).number(nullptr, c_per_m[1]).end_array();
    }
    return w.end_object().str();
  }
  static void on_controller(const lcm::ReceiveBuffer*, const std::string&, const pbn::controller_state_t* m, App* a) {
    if (m->kind != pbn::controller_state_t::KIND_COMMAND) return;
    a->commanded = true;
    for (int i = 0; i < 2; ++i) {
      a->cd_per_m[i] = m->cd_per_m[i];
      a->c_per_m[i] = m->c_meas_per_m[i];
    }
  }
  static void on_record(const lcm::ReceiveBuffer*, const std::string&, const pbn::run_record_t* m, App* a) {
    a->path_from(m->mission, "PBN_RUN_RECORD's mission", m->utime);
  }
  static void on_target(const lcm::ReceiveBuffer*, const std::string&, const pbn::target_t* m, App* a) {
    a->server.send_target(Eigen::Vector3d(m->position_m[0], m->position_m[1], m->position_m[2]), m->utime);
  }
  static void on_event(const lcm::ReceiveBuffer*, const std::string&, const pbn::event_t* m, App* a) {
    a->server.send_status(m->severity, m->code, m->state, m->text, m->utime);
  }
  void publish_target(const Eigen::Vector3d& p_m) {
    pbn::target_t t;
    t.utime = now_us();
    t.sequence = ++sequence;
    for (int i = 0; i < 3; ++i) t.position_m[i] = p_m(i);
    lcm->publish("PBN_TARGET", &t);
    ++published_targets;
  }
};

int usage() {
  std::fprintf(stderr,
               "usage: pbn-igtl [--config FILE] [--port N] [--lcm-url URL] [--scenario FILE] [--out DIR] [--max-s S] [--quiet]\n"
               "  an OpenIGTLink server (TCP, port 18944) of pbn's LCM channels: docs/slicer.md\n");
  return 2;
}
}  // namespace

static int run(int argc, char** argv) {
  std::string config_file, out, scenario, url;
  int port = -1;
  double max_s = 0.0;
  bool quiet = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--config")
        config_file = next();
      else if (a == "--port")
        port = std::stoi(next());
      else if (a == "--lcm-url")
        url = next();
      else if (a == "--scenario")
        scenario = next();
      else if (a == "--out")
        out = next();
      else if (a == "--max-s")
        max_s = std::stod(next());
      else if (a == "--quiet")
        quiet = true;
      else
        return usage();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "pbn-igtl: %s: %s\n", a.c_str(), e.what());
      return usage();
    }
  }
  App app;
  app.quiet = quiet;
  pbn::igtlink::IgtlConfig cfg;
  try {
    if (!config_file.empty()) cfg = pbn::igtlink::load_igtl_config(config_file);
    if (port >= 0) {
      if (port > 65535) throw pbn::ConfigError("--port " + std::to_string(port) + " is out of range: allowed [0, 65535]");
      cfg.port = port;
    }
    if (!url.empty()) cfg.lcm_url = url;
    app.server.open(cfg);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-igtl: %s\n", e.what());
    return 2;
  }
  lcm::LCM bus(cfg.lcm_url);
  if (!bus.good()) {
    std::fprintf(stderr, "pbn-igtl: cannot open LCM at %s\n", cfg.lcm_url.c_str());
    return 2;
  }
  app.lcm = &bus;
  bus.subscribeFunction("PBN_NEEDLE_SHAPE", &App::on_shape, &app);
  bus.subscribeFunction("PBN_RUN_RECORD", &App::on_record, &app);
  bus.subscribeFunction("PBN_TARGET", &App::on_target, &app);
  bus.subscribeFunction("PBN_EVENT", &App::on_event, &app);
  bus.subscribeFunction("PBN_CONTROLLER", &App::on_controller, &app);
  app.server.on_target = [&app](const Eigen::Vector3d& p) { app.publish_target(p); };
  if (!scenario.empty()) {
    std::ifstream in(scenario);
    if (!in) {
      std::fprintf(stderr, "pbn-igtl: --scenario %s: cannot open it\n", scenario.c_str());
      return 2;
    }
    app.path_from(std::string(std::istreambuf_iterator<char>(in), {}), scenario, now_us());  // reports its own errors
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  signal(SIGPIPE, SIG_IGN);
  std::printf("pbn-igtl: OpenIGTLink on TCP port %d, LCM %s\n", app.server.port(), cfg.lcm_url.c_str());
  std::fflush(stdout);
  const auto t0 = std::chrono::steady_clock::now();
  while (!g_stop) {
    if (app.server.service(50, bus.getFileno())) bus.handleTimeout(0);
    if (max_s > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > max_s) break;
  }
  const pbn::igtlink::IgtlCounters& n = app.server.counters();
  if (!out.empty()) {
    mkdir(out.c_str(), 0755);
    pbn::JsonWriter w;
    w.begin_object()
        .integer("port", app.server.port())
        .integer("shapes", app.shapes)
        .integer("paths", app.paths)
        .integer("clients_accepted", n.clients_accepted)
        .integer("clients_refused", n.clients_refused)
        .integer("clients_dropped_slow", n.clients_dropped_slow)
        .integer("transforms_sent", n.transforms)
        .integer("polydata_sent", n.polydata)
        .integer("points_sent", n.points)
        .integer("statuses_sent", n.statuses)
        .integer("strings_sent", n.strings)
        .integer("bytes_sent", n.bytes_sent)
        .integer("received", n.received)
        .integer("refused_crc", n.refused_crc)
        .integer("refused_size", n.refused_size)
        .integer("refused_type", n.refused_type)
        .integer("refused_device", n.refused_device)
        .integer("targets_received", n.targets_received)
        .integer("targets_published", app.published_targets)
        .end_object();
    std::ofstream(out + "/igtl_metrics.json") << w.str() << "\n";
  }
  if (!quiet)
    std::fprintf(stderr, "pbn-igtl: %ld shapes, %ld clients, %ld bytes sent; %ld received, %ld refused, %ld targets\n", app.shapes,
                 n.clients_accepted, n.bytes_sent, n.received, n.refused_crc + n.refused_size + n.refused_type + n.refused_device,
                 n.targets_received);
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbn-igtl: %s\n", e.what());
    return 1;
  }
}
