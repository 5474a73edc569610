// SocketCAN on a real vcan0 (CI runs this binary in ../shared/tools/run-in-vcan-vm.sh; on a
// kernel without AF_CAN it skips): the CANopen master boots four simulated EPOS4 nodes across
// two CAN_RAW sockets, with kernel filters; candump records the bus; and the real
// pbn-controller and pbn-virtual-bench processes run an insertion on vcan0.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <memory>
#include <sstream>
#include <thread>

#include "json_syntax.hpp"
#include "pbn/can/socketcan_bus.hpp"
#include "pbn/canopen/drive_network.hpp"
#include "pbn/canopen/simulated_drive.hpp"

using namespace pbn;

namespace {
bool have_vcan(std::string& why) {
  try {
    can::SocketCanBus probe("vcan0");
    return true;
  } catch (const std::exception& e) {
    why = e.what();
    return false;
  }
}
std::string env(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v ? v : fallback;
}
// argv[0] with its output in the file `out`; with `console` (a pipe), its stdin is the read end.
pid_t spawn(const std::vector<std::string>& argv, const std::string& out, const int* console = nullptr) {
  const pid_t p = fork();
  if (p == 0) {
    if (console) dup2(console[0], 0), close(console[1]);
    FILE* f = std::fopen(out.c_str(), "w");
    if (f) dup2(fileno(f), 1), dup2(fileno(f), 2);
    std::vector<char*> a;
    for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    execv(a[0], a.data());
    _exit(127);
  }
  return p;
}
std::string slurp(const std::string& f) {
  std::ifstream in(f);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

TEST(SocketCan, TheMasterBootsFourDrivesOnVcan0AndCandumpSeesTheSequence) {
  std::string why;
  if (!have_vcan(why)) GTEST_SKIP() << why;
  const std::string dump = "/tmp/pbn-candump.log";
  const pid_t cd = spawn({env("PBN_CANDUMP", "/usr/bin/candump"), "-L", "vcan0"}, dump);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  can::SocketCanBus master("vcan0"), drives_bus("vcan0");
  std::vector<canopen::SimulatedDrive> drives;
  std::array<canopen::DriveConfig, canopen::kDrives> dc{};
  for (int i = 0; i < canopen::kDrives; ++i) {
    canopen::SimulatedDriveConfig s;
    s.node_id = i + 1;
    drives.emplace_back(s);
    dc[static_cast<std::size_t>(i)].node_id = i + 1;
  }
  canopen::MasterConfig mc;
  canopen::DriveNetwork net;
  net.configure(mc, dc, master);  // kernel filters: EMCY, TPDO1, SDO and heartbeat of nodes 1-4
  for (auto& d : drives) d.power_on(0.0);
  net.begin(0.0);
  double t = 0.0, next_sync = 0.0;
  int k = 0;
  for (; k < 5000 && !net.all_operational(); ++k) {
    t += 1e-3;
    can::Frame f;
    while (drives_bus.receive(f))
      for (auto& d : drives) d.on_frame(f, t, drives_bus);
    for (auto& d : drives) d.step(t, 1e-3, drives_bus);
    std::this_thread::sleep_for(std::chrono::microseconds(200));  // let the kernel deliver
    net.poll(t);
    if (t >= next_sync) net.cycle(t), next_sync += mc.sync_period_s;
  }
  ASSERT_TRUE(net.all_operational()) << net.link(0).status().describe();
  EXPECT_EQ(net.counters().foreign_frames, 0u) << "the kernel filters keep NMT, SYNC and RPDOs out";
  EXPECT_EQ(master.counters().tx_queue_full, 0u);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(cd, SIGINT);
  waitpid(cd, nullptr, 0);
  const std::string log = slurp(dump);
  EXPECT_NE(log.find("vcan0 000#8201"), std::string::npos) << "NMT reset communication of node 1";
  EXPECT_NE(log.find("vcan0 701#00"), std::string::npos) << "boot-up of node 1";
  EXPECT_NE(log.find("vcan0 601#2F606000"), std::string::npos) << "SDO write 0x6060 (modes of operation)";
  EXPECT_NE(log.find("vcan0 080#"), std::string::npos) << "SYNC";
  EXPECT_NE(log.find("vcan0 181#"), std::string::npos) << "TPDO1 of node 1";
  std::printf("candump recorded %zu lines\n", static_cast<std::size_t>(std::count(log.begin(), log.end(), '\n')));
}

namespace {
// One run of the two processes on vcan0: their exit codes and each loop's latest wake-up [ms].
struct VcanRun {
  int controller_exit = -1, bench_exit = -1;
  double controller_late_ms = 0.0, bench_late_ms = 0.0;
  std::string controller_log, bench_log, bench_metrics, candump;
};
double late_ms(const std::string& json) {
  const std::string key = "\"loop_max_late_ms\": ";
  const auto at = json.find(key);
  return at == std::string::npos ? 0.0 : std::atof(json.c_str() + at + key.size());
}
VcanRun run_on_vcan(const std::string& apps, const std::string& cfg) {
  for (const char* f : {"/tmp/controller_metrics.json", "/tmp/virtual_bench_metrics.json"}) std::remove(f);
  const pid_t cd = spawn({env("PBN_CANDUMP", "/usr/bin/candump"), "-L", "vcan0"}, "/tmp/pbn-candump-run.log");
  const pid_t vb = spawn({apps + "/pbn-virtual-bench", "--config", cfg, "--out", "/tmp"}, "/tmp/pbn-vb.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const pid_t ctl =
      spawn({apps + "/pbn-controller", "--config", cfg, "--auto-start", "--stop-depth-mm", "2", "--lcm-url", "", "--out", "/tmp"},
            "/tmp/pbn-ctl.log");
  int status = 0, vb_status = 0;
  waitpid(ctl, &status, 0);
  waitpid(vb, &vb_status, 0);
  kill(cd, SIGINT);
  waitpid(cd, nullptr, 0);
  VcanRun r;
  if (WIFEXITED(status)) r.controller_exit = WEXITSTATUS(status);
  if (WIFEXITED(vb_status)) r.bench_exit = WEXITSTATUS(vb_status);
  r.controller_log = slurp("/tmp/pbn-ctl.log");
  r.bench_log = slurp("/tmp/pbn-vb.log");
  r.bench_metrics = slurp("/tmp/virtual_bench_metrics.json");
  r.candump = slurp("/tmp/pbn-candump-run.log");
  r.controller_late_ms = late_ms(slurp("/tmp/controller_metrics.json"));
  r.bench_late_ms = late_ms(r.bench_metrics);
  return r;
}
}  // namespace

TEST(SocketCan, TheControllerAndTheVirtualBenchRunAnInsertionOnVcan0) {
  std::string why;
  if (!have_vcan(why)) GTEST_SKIP() << why;
  const std::string apps = env("PBN_APPS", ""), cfg = env("PBN_VCAN_CONFIG", "");
  if (apps.empty() || cfg.empty()) GTEST_SKIP() << "PBN_APPS and PBN_VCAN_CONFIG not set";
  // The rule of test/e2e/bench_e2e.py: a run that failed while either program woke later than the
  // tightest supervision window (50 ms: 5 missed TPDOs at 100 Hz) says nothing about the software
  // and runs again, three runs in all; a failure without such a stall fails.
  constexpr double kStallLimit_ms = 50.0;
  VcanRun r;
  for (int attempt = 1; attempt <= 3; ++attempt) {
    r = run_on_vcan(apps, cfg);
    std::printf("%s\nlatest wake-up %.1f ms (pbn-controller), %.1f ms (pbn-virtual-bench)\n", r.controller_log.c_str(),
                r.controller_late_ms, r.bench_late_ms);
    const bool ok = r.controller_exit == 0 && r.bench_exit == 0;
    if (ok || std::max(r.controller_late_ms, r.bench_late_ms) <= kStallLimit_ms) break;
    std::printf("attempt %d invalid: a host stall beyond %.0f ms; running it again\n", attempt, kStallLimit_ms);
  }
  EXPECT_EQ(r.controller_exit, 0) << r.controller_log;
  EXPECT_EQ(r.bench_exit, 0) << r.bench_log;
  EXPECT_NE(r.bench_metrics.find("\"drives_stopped\": true"), std::string::npos) << r.bench_metrics;
  EXPECT_NE(r.candump.find("vcan0 201#"), std::string::npos) << "RPDO1 targets of node 1";
  std::printf("candump recorded %zu lines of the insertion\n",
              static_cast<std::size_t>(std::count(r.candump.begin(), r.candump.end(), '\n')));
}

TEST(SocketCan, AgainstFourCANopenNodeDevicesTheMasterNamesTheRefusedObjectAndExits2) {
  // An independent CANopen stack (CANopenNode's demo device, the DS301 example dictionary: no
  // CiA 402 profile) as nodes 1-4: the master boots them, and its SDO upload of 0x6502 is
  // aborted with 0x06020000. The run must end with the configuration-failure code at once (no
  // drive was enabled, so the safe state needs no feedback), the message must name the node, the
  // object and the abort code in full, and controller_metrics.json must stay valid JSON.
  std::string why;
  if (!have_vcan(why)) GTEST_SKIP() << why;
  const std::string apps = env("PBN_APPS", ""), cfg = env("PBN_VCAN_CONFIG", ""), canopend = env("PBN_CANOPEND", "");
  if (apps.empty() || cfg.empty() || canopend.empty()) GTEST_SKIP() << "PBN_APPS, PBN_VCAN_CONFIG and PBN_CANOPEND not set";
  std::vector<pid_t> nodes;
  for (int id = 1; id <= 4; ++id)
    nodes.push_back(spawn({canopend, "vcan0", "-i", std::to_string(id)}, "/tmp/canopend-" + std::to_string(id) + ".log"));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  mkdir("/tmp/conode", 0755);
  std::remove("/tmp/conode/controller_metrics.json");
  const pid_t ctl =
      spawn({apps + "/pbn-controller", "--config", cfg, "--auto-start", "--lcm-url", "", "--out", "/tmp/conode"}, "/tmp/conode/ctl.log");
  int status = 0;
  waitpid(ctl, &status, 0);
  for (pid_t p : nodes) kill(p, SIGTERM);
  for (pid_t p : nodes) waitpid(p, nullptr, 0);
  const std::string log = slurp("/tmp/conode/ctl.log"), metrics = slurp("/tmp/conode/controller_metrics.json");
  std::printf("%s\n", log.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 2) << "the configuration-failure code";
  const std::regex full(
      "node [1-4]: configure: SDO read 0x6502:00 \\(supported drive modes 0x6502\\) aborted with 0x06020000: "
      "object does not exist in the object dictionary");
  EXPECT_TRUE(std::regex_search(log, full)) << log;
  EXPECT_EQ(test::JsonSyntax::check(metrics), "") << metrics;
  EXPECT_TRUE(std::regex_search(metrics, full)) << metrics;
  EXPECT_NE(metrics.find("\"exit_code\": 2"), std::string::npos) << metrics;
  EXPECT_EQ(log.find("safe-state-unconfirmed"), std::string::npos) << "no drive was enabled: nothing to confirm";
}

namespace {
// A process with a pipe to its stdin (the operator's console) and its output in a file.
struct Console {
  pid_t pid = -1;
  int in = -1;
  std::string out;
  void say(const std::string& line) const {
    const std::string l = line + "\n";
    if (write(in, l.data(), l.size()) != static_cast<ssize_t>(l.size())) std::perror("console write");
  }
};
Console spawn_console(const std::vector<std::string>& argv, const std::string& out) {
  int fds[2];
  if (pipe(fds) != 0) return {};
  const pid_t p = spawn(argv, out, fds);
  close(fds[0]);
  return Console{p, fds[1], out};
}
// Waits until the file holds a match of the pattern (true) or the time is up (false).
bool wait_for(const std::string& file, const std::string& pattern, double seconds) {
  const std::regex re(pattern);
  for (int i = 0; i < static_cast<int>(seconds * 20); ++i) {
    if (std::regex_search(slurp(file), re)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}
int wait_exit(pid_t p, double seconds) {
  int status = 0;
  for (int i = 0; i < static_cast<int>(seconds * 20); ++i) {
    if (waitpid(p, &status, WNOHANG) == p) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  kill(p, SIGKILL);
  waitpid(p, &status, 0);
  return -1;
}
int count_of(const std::string& text, const std::string& what) {
  int n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}
std::string last_line_with(const std::string& text, const std::string& what) {
  const std::size_t at = text.rfind(what);
  if (at == std::string::npos) return "";
  const std::size_t begin = text.rfind('\n', at), end = text.find('\n', at);
  return text.substr(begin == std::string::npos ? 0 : begin + 1, end == std::string::npos ? std::string::npos : end - begin - 1);
}
}  // namespace

TEST(SocketCan, FourCiA402DevicesOnCANopenNodeAreHomedJoggedQuickStoppedOnTheirEmcyAndReleased) {
  // pbn's CiA 402 device on CANopenNode (test/cia402_device: the EPOS4-like dictionary, the state
  // machine, homing, CSP at SYNC) as nodes 1-4; pbn-controller --drives-only at the console.
  // Session 1: configure (identity, units, limits, PDO mapping), home (method 37), enable, jog
  // segment 1 by 1.5 mm; then node 3 raises EMCY 0x4210 on demand: every drive is quick-stopped,
  // the session ends with the fault code and the others released. Session 2, the devices still
  // running: node 3's fault is reset by the enable sequence, the drives are homed again, segment
  // 2 jogs by -0.5 mm, "stop" ends it with exit 0. Every device must then be "switch on
  // disabled", pre-operational, with its heartbeat consumer off, and stay so after the master's
  // heartbeat ends.
  std::string why;
  if (!have_vcan(why)) GTEST_SKIP() << why;
  const std::string apps = env("PBN_APPS", ""), cfg = env("PBN_CIA402_CONFIG", ""), device = env("PBN_CIA402_DEVICE", "");
  if (apps.empty() || cfg.empty() || device.empty()) GTEST_SKIP() << "PBN_APPS, PBN_CIA402_CONFIG and PBN_CIA402_DEVICE not set";
  std::vector<pid_t> nodes;
  auto device_log = [](int id) { return "/tmp/cia402-" + std::to_string(id) + ".log"; };
  for (int id = 1; id <= 4; ++id) nodes.push_back(spawn({device, "vcan0", "-i", std::to_string(id)}, device_log(id)));
  for (int id = 1; id <= 4; ++id) ASSERT_TRUE(wait_for(device_log(id), "cia402 node [1-4]: up", 5.0)) << slurp(device_log(id));
  const std::vector<std::string> session = {apps + "/pbn-controller", "--config", cfg, "--drives-only", "--lcm-url", "", "--max-s", "60"};
  auto run = [&](const std::string& dir) {
    mkdir(dir.c_str(), 0755);
    std::vector<std::string> a = session;
    a.insert(a.end(), {"--out", dir});
    return spawn_console(a, dir + "/ctl.log");
  };

  Console one = run("/tmp/cia402-1");
  ASSERT_TRUE(wait_for(one.out, "\\bhomed\\b", 20.0)) << slurp(one.out);
  one.say("jog 1 1.5");
  // The feedback is a SYNC behind (the TPDO is sent at SYNC before the device takes the target).
  EXPECT_TRUE(wait_for(one.out, "jogged.*segment 1 at 1\\.(4[89]|50)", 10.0)) << slurp(one.out);
  kill(nodes[2], SIGUSR1);
  const int one_exit = wait_exit(one.pid, 20.0);
  close(one.in);
  const std::string log1 = slurp(one.out);
  std::printf("session 1:\n%s\n", log1.c_str());
  EXPECT_EQ(one_exit, 3) << "a drive fault, the safe state confirmed";
  // The EMCY, or the TPDO with the fault bit when the device's SYNC came between its fault and
  // its EMCY (CANopenNode sends the TPDO first in that iteration): whichever the master saw first.
  EXPECT_TRUE(std::regex_search(log1, std::regex("node 3: (EMCY 0x4210 \\(excess temperature \\(device\\)\\), error register 0x01|"
                                                 "drive fault \\(statusword 0x[0-9A-F]{4}, fault; last EMCY 0x0000)")))
      << log1;
  for (int id : {1, 2, 4}) EXPECT_TRUE(wait_for(device_log(id), "operation enabled -> quick stop active", 1.0)) << slurp(device_log(id));
  EXPECT_TRUE(wait_for(device_log(3), "-> fault \\(EMCY 0x4210 on demand", 1.0)) << slurp(device_log(3));
  const std::string metrics1 = slurp("/tmp/cia402-1/drives_metrics.json");
  EXPECT_EQ(test::JsonSyntax::check(metrics1), "") << metrics1;
  EXPECT_EQ(count_of(metrics1, "\"phase\": \"released\""), 4) << "node 3 too, in its fault: " << metrics1;

  Console two = run("/tmp/cia402-2");
  ASSERT_TRUE(wait_for(two.out, "\\bhomed\\b", 20.0)) << slurp(two.out) << slurp(device_log(3));
  two.say("jog 2 -0.5");
  EXPECT_TRUE(wait_for(two.out, "jogged.*segment 2 at -0\\.(4[89]|50)", 10.0)) << slurp(two.out);
  two.say("stop");
  const int two_exit = wait_exit(two.pid, 20.0);
  close(two.in);
  const std::string log2 = slurp(two.out), metrics = slurp("/tmp/cia402-2/drives_metrics.json");
  std::printf("session 2:\n%s\n", log2.c_str());
  EXPECT_EQ(two_exit, 0) << log2;
  EXPECT_EQ(test::JsonSyntax::check(metrics), "") << metrics;
  EXPECT_EQ(count_of(metrics, "\"phase\": \"released\""), 4) << metrics;

  std::this_thread::sleep_for(std::chrono::milliseconds(600));  // beyond the 250 ms consumer timeout
  for (pid_t p : nodes) kill(p, SIGTERM);
  for (pid_t p : nodes) waitpid(p, nullptr, 0);
  // Each device homed twice; the counter reads from the second home: node 2 at -0.5 mm (77824
  // increments per mm), the others at 0; node 1 was found 1.5 mm from its first home.
  const int position[] = {0, -38912, 0, 0};
  for (int id = 1; id <= 4; ++id) {
    const std::string log = slurp(device_log(id)), end = last_line_with(log, ": end: ");
    std::printf("%s\n", end.c_str());
    EXPECT_NE(end.find("end: switch on disabled, NMT 127, position " + std::to_string(position[id - 1]) + " inc"), std::string::npos)
        << log;
    EXPECT_NE(end.find("heartbeat consumer 0x00000000"), std::string::npos) << log;
    EXPECT_NE(end.find(", 2 homings"), std::string::npos) << log;
    EXPECT_EQ(log.find("heartbeat consumer timeout"), std::string::npos) << log;
    EXPECT_EQ(log.find("following error"), std::string::npos) << log;
  }
  EXPECT_NE(slurp(device_log(1)).find("homing method 37 attained: the counter 116736 -> 0 inc"), std::string::npos) << slurp(device_log(1));
  EXPECT_NE(last_line_with(slurp(device_log(3)), ": end: ").find("1 faults (last EMCY 0x0000)"), std::string::npos) << slurp(device_log(3));
}
