#include "pbn/bench/telemetry.hpp"
#include "pbn/bench/run_record.hpp"
#include "pbn/bench/target_input.hpp"
#include "pbn/units.hpp"

#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <fstream>
#include <cstdio>
#include <mutex>
#include <stdexcept>

#include "pbn/can/can_bus.hpp"
#include "pbn/canopen/codec.hpp"
#include "pbn/canopen/drive.hpp"
#include "pbn/command_t.hpp"
#include "pbn/controller_state_t.hpp"
#include "pbn/drive_state_t.hpp"
#include "pbn/event_t.hpp"
#include "pbn/fbg_peaks_t.hpp"
#include "pbn/fbg_reference_t.hpp"
#include "pbn/loop_stats_t.hpp"
#include "pbn/needle_shape_t.hpp"
#include "pbn/run_record_t.hpp"
#include "pbn/target_t.hpp"

namespace pbn {

struct TelemetryPublisher::Impl {
  std::unique_ptr<lcm::LCM> bus, log;
  bool echo = false;
  std::mutex cmd_mutex;  // between the LCM handler and take_command(), both non-real-time
  std::string command;
  std::unique_ptr<std::ofstream> shape_csv, decisions_csv;

  TargetInput* targets = nullptr;
  // Handlers as plain functions with a context (subscribeFunction): LCM's member-function
  // subscription calls through a pointer to member, which UBSan reports as a null member access
  // in lcm-cpp-impl.hpp (LCM 1.4, seen in CI's sanitize stage).
  static void on_command(const lcm::ReceiveBuffer*, const std::string&, const pbn::command_t* m, Impl* self) {
    std::lock_guard<std::mutex> g(self->cmd_mutex);
    self->command = m->command;
  }
  static void on_target(const lcm::ReceiveBuffer*, const std::string&, const pbn::target_t* m, Impl* self) {
    if (self->log) self->log->publish(channel::kTarget, m);  // the readings as received, for the record
    TargetReading r;
    r.position_m = Eigen::Vector3d(m->position_m[0], m->position_m[1], m->position_m[2]);
    r.sequence = m->sequence;
    r.utime = m->utime;
    (void)self->targets->post(r);  // refusals are counted there
  }
  template <typename M>
  void publish(const char* ch, const M& m) {
    if (bus) bus->publish(ch, &m);
    if (log) log->publish(ch, &m);
  }
};

namespace {
std::runtime_error cannot_open(const std::string& url) {
  return std::runtime_error("lcm.url = \"" + url + "\": LCM could not open it (a multicast route is needed: see docs/bench.md)");
}
std::int64_t utime_now() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}
}  // namespace

TelemetryPublisher::TelemetryPublisher(TelemetryRing& ring, const std::string& url, const std::string& log_file, bool echo)
    : impl_(new Impl), ring_(ring) {
  impl_->echo = echo;
  if (!url.empty()) {
    impl_->bus = std::make_unique<lcm::LCM>(url);
    if (!impl_->bus->good()) throw cannot_open(url);
    impl_->bus->subscribeFunction(channel::kCommand, &Impl::on_command, impl_.get());
  }
  if (!log_file.empty()) {
    impl_->log = std::make_unique<lcm::LCM>("file://" + log_file + "?mode=w");
    if (!impl_->log->good()) throw std::runtime_error("--log " + log_file + ": cannot write the LCM log file");
  }
}

TelemetryPublisher::~TelemetryPublisher() { stop(); }

std::string TelemetryPublisher::take_command() {
  std::lock_guard<std::mutex> g(impl_->cmd_mutex);
  std::string c;
  c.swap(impl_->command);
  return c;
}

struct TargetSender::Impl {
  lcm::LCM bus;
  std::int64_t sequence = 0;
  explicit Impl(const std::string& url) : bus(url) {}
};

TargetSender::TargetSender(const std::string& url) : impl_(new Impl(url)) {
  if (!impl_->bus.good()) throw cannot_open(url);
}
TargetSender::~TargetSender() = default;

void TargetSender::send(double x_m, double y_m, double z_m) {
  pbn::target_t m;
  m.utime = utime_now();
  m.sequence = ++impl_->sequence;
  m.position_m[0] = x_m, m.position_m[1] = y_m, m.position_m[2] = z_m;
  impl_->bus.publish(channel::kTarget, &m);
}

void TelemetryPublisher::feed_targets(TargetInput& in) {
  impl_->targets = &in;
  if (impl_->bus) impl_->bus->subscribeFunction(channel::kTarget, &Impl::on_target, impl_.get());
}

void TelemetryPublisher::write_csv(const std::string& dir) {
  impl_->shape_csv = std::make_unique<std::ofstream>(dir + "/controller_shape.csv");
  impl_->decisions_csv = std::make_unique<std::ofstream>(dir + "/controller_decisions.csv");
  if (!*impl_->shape_csv || !*impl_->decisions_csv) throw std::runtime_error("--out " + dir + ": cannot write the CSV files");
  *impl_->shape_csv << "t_s,state,depth_mm,recon_x_mm,recon_y_mm,recon_z_mm,e_pos_mm,c1_per_m,c2_per_m\n";
  *impl_->decisions_csv << "t_s,state,kind,cycle,tick,cd1_per_m,cd2_per_m,c1_per_m,c2_per_m,u1_per_m,u2_per_m,od1_mm,od2_mm,od3_mm,od4_mm,"
                           "l1_mm,l2_mm,l3_mm,l4_mm,saturated\n";
}

void TelemetryPublisher::record_run(const RunRecord& r) {
  pbn::run_record_t m;
  m.utime = utime_now();
  m.record_version = pbn::run_record_t::RECORD_VERSION;
  m.program = r.program, m.source = r.source, m.host = r.host, m.started_utc = r.started_utc;
  m.bench_config_file = r.bench_config_file, m.bench_config = r.bench_config;
  m.scenario_file = r.scenario_file, m.scenario = r.scenario, m.mission = r.mission;
  m.interrogator_protocol = r.interrogator_protocol, m.reference_file = r.reference_file;
  impl_->publish(channel::kRunRecord, m);
}

void TelemetryPublisher::start() {
  stop_.store(false);
  thread_ = std::thread([this] {
    TelemetryRecord r;
    Impl& I = *impl_;
    bool ended = false;
    for (;;) {
      bool any = false;
      while (ring_.pop(r)) {
        any = true;
        const std::int64_t ut = utime_now();
        switch (r.kind) {
          case TelemetryRecord::kPeaks: {
            pbn::fbg_peaks_t m;
            m.utime = ut;
            m.t_s = r.t_s;
            m.sample_number = r.peaks.sample_number;
            m.num_channels = static_cast<std::int16_t>(r.peaks.channels);
            m.peak_count.assign(r.peaks.counts, r.peaks.counts + r.peaks.channels);
            m.num_peaks = r.peaks.n;
            m.wavelength_nm.assign(r.peaks.nm, r.peaks.nm + r.peaks.n);
            for (int i = 0; i < 4; ++i) m.segment_tip_depth_m[i] = r.peaks.depths_m[i];
            m.truncated = r.peaks.truncated;
            I.publish(channel::kPeaks, m);
            break;
          }
          case TelemetryRecord::kReference: {
            pbn::fbg_reference_t m;
            m.utime = ut;
            m.fibers = static_cast<std::int16_t>(r.reference.fibers);
            m.gratings = static_cast<std::int16_t>(r.reference.gratings);
            m.cores = static_cast<std::int16_t>(r.reference.cores);
            m.num_values = r.reference.fibers * r.reference.gratings * r.reference.cores;
            m.wavelength_nm.assign(r.reference.nm, r.reference.nm + m.num_values);
            I.publish(channel::kReference, m);
            break;
          }
          case TelemetryRecord::kShape: {
            pbn::needle_shape_t m;
            m.utime = ut;
            m.t_s = r.t_s;
            m.valid = r.shape.valid;
            for (int i = 0; i < 3; ++i) m.tip_position_m[i] = r.shape.tip_p[i];
            for (int i = 0; i < 9; ++i) m.tip_rotation[i] = r.shape.tip_R[i];
            for (int i = 0; i < 2; ++i) m.tip_curvature_per_m[i] = r.shape.tip_c[i];
            m.tip_depth_m = r.shape.depth_m;
            m.e_pos_m = r.shape.e_pos_m;
            m.num_points = r.shape.n;
            m.points_m.assign(static_cast<std::size_t>(r.shape.n), std::vector<double>(3, 0.0));
            for (int k = 0; k < r.shape.n; ++k)
              for (int i = 0; i < 3; ++i) m.points_m[static_cast<std::size_t>(k)][static_cast<std::size_t>(i)] = r.shape.pts[k][i];
            I.publish(channel::kShape, m);
            if (I.shape_csv)
              *I.shape_csv << r.t_s << ',' << to_string(r.state) << ',' << units::m_to_mm(m.tip_depth_m) << ','
                           << units::m_to_mm(m.tip_position_m[0]) << ',' << units::m_to_mm(m.tip_position_m[1]) << ','
                           << units::m_to_mm(m.tip_position_m[2]) << ',' << units::m_to_mm(m.e_pos_m) << ',' << m.tip_curvature_per_m[0]
                           << ',' << m.tip_curvature_per_m[1] << '\n';
            break;
          }
          case TelemetryRecord::kController: {
            const ControllerRecord& c = r.controller;
            pbn::controller_state_t m;
            m.utime = ut;
            m.t_s = r.t_s;
            m.state = to_string(r.state);
            m.kind = c.kind;
            m.cycle = c.cycle;
            m.tick = c.tick;
            for (int i = 0; i < 2; ++i) {
              m.cd_per_m[i] = c.cd[i];
              m.c_meas_per_m[i] = c.c_meas[i];
              m.zeta1_per_m[i] = c.zeta1[i];
              m.zeta2[i] = c.zeta2[i];
              m.u_per_m[i] = c.u[i];
              m.u_achieved_per_m[i] = c.u_ach[i];
            }
            for (int i = 0; i < 4; ++i) {
              m.od_m[i] = c.od[i];
              m.o_m[i] = c.o[i];
              m.s_distal_m[i] = c.s[i];
              m.insertion_setpoint_m[i] = c.l_set[i];
            }
            for (int i = 0; i < 3; ++i) m.pseudo_target_m[i] = c.pseudo[i], m.goal_m[i] = c.goal[i], m.aim_m[i] = c.aim[i];
            m.e_pos_m = c.e_pos;
            m.advance_from_m = c.adv_from;
            m.advance_to_m = c.adv_to;
            m.saturated = c.saturated;
            I.publish(channel::kController, m);
            if (I.decisions_csv) {
              static const char* kinds[] = {"start", "guide", "command", "observe", "advance"};
              std::ofstream& o = *I.decisions_csv;
              o << r.t_s << ',' << to_string(r.state) << ',' << (c.kind >= 0 && c.kind <= 4 ? kinds[c.kind] : "?") << ',' << c.cycle << ','
                << c.tick << ',' << c.cd[0] << ',' << c.cd[1] << ',' << c.c_meas[0] << ',' << c.c_meas[1] << ',' << c.u[0] << ',' << c.u[1];
              for (int i = 0; i < 4; ++i) o << ',' << units::m_to_mm(c.od[i]);
              for (int i = 0; i < 4; ++i) o << ',' << units::m_to_mm(c.l_set[i]);
              o << ',' << (c.saturated ? 1 : 0) << '\n';
            }
            break;
          }
          case TelemetryRecord::kDrives: {
            const DrivesRecord& d = r.drives;
            pbn::drive_state_t m;
            m.utime = ut;
            m.t_s = r.t_s;
            m.num_drives = 4;
            for (int i = 0; i < 4; ++i) {
              m.node_id.push_back(d.node[i]);
              m.link_phase.push_back(canopen::to_string(static_cast<canopen::LinkPhase>(d.phase[i])));
              m.cia402_state.push_back(canopen::to_string(static_cast<canopen::DriveState>(d.cia[i])));
              m.statusword.push_back(d.statusword[i]);
              m.controlword.push_back(d.controlword[i]);
              m.position_m.push_back(d.pos_m[i]);
              m.target_m.push_back(d.target_m[i]);
              m.last_emcy.push_back(d.emcy[i]);
              m.heartbeat_age_s.push_back(d.hb_age_s[i]);
            }
            m.bus_state = can::to_string(static_cast<can::BusState>(d.bus_state));
            m.tx_frames = d.tx;
            m.rx_frames = d.rx;
            m.tx_queue_full = d.tx_full;
            m.error_frames = d.err_frames;
            I.publish(channel::kDrives, m);
            break;
          }
          case TelemetryRecord::kEvent: {
            pbn::event_t m;
            m.utime = ut;
            m.t_s = r.t_s;
            m.severity = static_cast<std::int8_t>(r.event.severity);
            m.code = r.event.code != nullptr ? r.event.code : "";
            m.state = to_string(r.state);
            m.text = r.event.text.str();  // the one place an event's text is formatted
            I.publish(channel::kEvent, m);
            if (I.echo)
              std::fprintf(stderr, "[%9.3f s] %-7s %-22s %s\n", r.t_s,
                           m.severity == 2   ? "FAULT"
                           : m.severity == 1 ? "warning"
                                             : "info",
                           m.code.c_str(), m.text.c_str());
            break;
          }
          case TelemetryRecord::kStats: {
            const StatsRecord& s = r.stats;
            pbn::loop_stats_t m;
            m.utime = ut;
            m.t_s = r.t_s;
            m.rate_hz = s.rate_hz;
            m.cycles = s.cycles;
            m.overruns = s.overruns;
            m.latency_median_ns = s.p50;
            m.latency_p99_ns = s.p99;
            m.latency_p999_ns = s.p999;
            m.latency_max_ns = s.max;
            m.max_cycle_ns = s.max_cycle;
            m.num_bins = 201;
            m.latency_histogram.assign(s.bins, s.bins + 201);
            m.telemetry_dropped = s.dropped;
            m.datagrams_accepted = s.accepted;
            m.datagrams_invalid = s.invalid;
            m.datagrams_lost = s.lost;
            m.datagrams_stale = s.stale;
            m.sched_fifo = s.fifo;
            m.memory_locked = s.locked;
            I.publish(channel::kStats, m);
            break;
          }
          case TelemetryRecord::kEnd: ended = true; break;
        }
        published_.fetch_add(1);
      }
      if (I.bus) I.bus->handleTimeout(0);
      if (ended || (stop_.load() && ring_.size() == 0)) break;
      if (!any) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  });
}

void TelemetryPublisher::stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

}  // namespace pbn
