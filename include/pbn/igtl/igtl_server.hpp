#pragma once
// pbn-igtl's OpenIGTLink side (docs/slicer.md): a TCP server for 3D Slicer's OpenIGTLinkIF and
// any other OpenIGTLink client, fed by what pbn publishes on LCM (the app, apps/pbn_igtl.cpp, does
// the LCM side). It sends, in the image (RAS) frame through the configured registration, in mm:
//   TRANSFORM "pbn_tip"     the reconstructed tip pose, per shape message;
//   POLYDATA  "pbn_needle"  the reconstructed needle as a polyline, per shape message;
//   POLYDATA  "pbn_path"    the reference path, to each client when it connects and when it changes;
//   POINT     "pbn_target"  each target reading;
//   STATUS    "pbn_state"   each event: the controller's state and its last event;
//   STRING    (send_string) the app's "pbn_loop": depth, error and the curvature pairs (JSON text),
//             per shape message (apps/pbn_igtl.cpp).
// It receives POINT or TRANSFORM "pbn_target" and hands the position, back in the needle's start
// frame [m], to on_target (the app publishes it on PBN_TARGET). An incoming message with a wrong
// CRC, a body beyond max_body_bytes, an unknown type or another device is refused and counted; a
// body size beyond the bound closes that connection (the stream cannot be trusted after it), and
// a client that stops reading is dropped once max_queued_bytes wait for it. Every other client
// is served on. One thread: service() polls the clients and, optionally, the LCM socket.

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace pbn::igtlink {

struct IgtlConfig {
  int port = 18944;                                               ///< OpenIGTLink's default port; 0: any free one
  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0";        ///< where the bench publishes
  Eigen::Matrix4d registration_mm = Eigen::Matrix4d::Identity();  ///< RAS [mm] from the needle's start frame [mm], rigid
  int max_clients = 16;
  std::size_t max_body_bytes = 1u << 20;    ///< an incoming message's body [bytes]
  std::size_t max_queued_bytes = 8u << 20;  ///< waiting for one client [bytes]
};

/// Reads an [igtl] table (port, lcm_url, registration: 16 numbers, row by row, translation in mm,
/// max_clients, max_body_kb, max_queued_kb); a bad value is a ConfigError naming the file, the key
/// and the allowed range.
IgtlConfig load_igtl_config(const std::string& file);
/// A registration must be rigid: the rotation orthonormal within 1e-6 with determinant +1, the
/// last row 0 0 0 1, the translation within +-10 m. Throws ConfigError naming `key`.
void validate_registration(const Eigen::Matrix4d& m, const std::string& key);

struct IgtlCounters {
  long clients_accepted = 0, clients_refused = 0, clients_dropped_slow = 0, clients_closed = 0;
  long transforms = 0, polydata = 0, points = 0, statuses = 0, strings = 0;  ///< messages sent (each to every client)
  long bytes_sent = 0;
  long received = 0, refused_crc = 0, refused_size = 0, refused_type = 0, refused_device = 0, targets_received = 0;
};

/// The reconstructed needle of one shape message, in the needle's start frame [m].
struct NeedleShapeView {
  std::int64_t utime_us = 0;
  Eigen::Matrix4d tip_pose_m = Eigen::Matrix4d::Identity();  ///< [T N1 N2 p]
  const double* points_m = nullptr;                          ///< x, y, z per point
  int num_points = 0;
};

class IgtlServer {
 public:
  IgtlServer() = default;
  IgtlServer(const IgtlServer&) = delete;
  IgtlServer& operator=(const IgtlServer&) = delete;
  ~IgtlServer();

  /// Validates the configuration and listens; std::runtime_error naming the port if it cannot.
  void open(const IgtlConfig& cfg);
  int port() const { return port_; }
  /// Waits up to timeout_ms for the clients and for extra_fd (-1: none); accepts, reads and writes.
  /// True when extra_fd became readable.
  bool service(int timeout_ms, int extra_fd = -1);

  void send_shape(const NeedleShapeView& s);
  /// The reference path [m], sent now and to every client that connects later.
  void set_path(const std::vector<Eigen::Vector3d>& points_m, std::int64_t utime_us);
  void send_target(const Eigen::Vector3d& p_m, std::int64_t utime_us);
  /// severity: 0 info, 1 warning, 2 fault (the STATUS code OK, OK with subcode 1, or PANIC).
  void send_status(int severity, const std::string& code, const std::string& state, const std::string& text, std::int64_t utime_us);
  /// A STRING message (US-ASCII text, at most 65535 bytes: longer text is cut).
  void send_string(const char* device, const std::string& text, std::int64_t utime_us);

  /// A target a client sent ("pbn_target"), in the needle's start frame [m].
  std::function<void(const Eigen::Vector3d& p_m)> on_target;

  const IgtlCounters& counters() const { return n_; }
  int clients() const { return static_cast<int>(clients_.size()); }
  /// RAS [mm] of a point of the start frame [m], and back.
  Eigen::Vector3d to_image_mm(const Eigen::Vector3d& p_m) const;
  Eigen::Vector3d from_image_mm(const Eigen::Vector3d& p_mm) const;

 private:
  struct Client {
    int fd = -1;
    std::string in, out;
    bool close = false;
  };
  void accept_clients();
  void read_client(Client& c);
  void write_client(Client& c);
  void handle_message(const std::string& header, const std::string& body);
  void broadcast(const std::string& bytes);
  void queue(Client& c, const std::string& bytes);

  IgtlConfig cfg_;
  Eigen::Matrix4d reg_inverse_ = Eigen::Matrix4d::Identity();
  int listen_fd_ = -1, port_ = 0;
  std::vector<Client> clients_;
  std::string path_message_;  // POLYDATA pbn_path, packed, for clients that connect later
  IgtlCounters n_;
};

}  // namespace pbn::igtlink
