#include "pbn/igtl/igtl_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <Eigen/LU>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <igtlMessageHeader.h>
#include <igtl_header.h>
#include <igtlPointMessage.h>
#include <igtlPolyDataMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTimeStamp.h>
#include <igtlTransformMessage.h>

#include "pbn/config/toml_reader.hpp"
#include "pbn/units.hpp"

namespace pbn::igtlink {

namespace {
constexpr std::size_t kHeaderBytes = IGTL_HEADER_SIZE;  // 58: version, type, device, time stamp, body size, CRC-64
constexpr const char* kTarget = "pbn_target";

void stamp(igtl::MessageBase& m, std::int64_t utime_us) {
  igtl::TimeStamp::Pointer ts = igtl::TimeStamp::New();
  ts->SetTimeInNanoseconds(static_cast<igtlUint64>(utime_us) * 1000u);
  m.SetTimeStamp(ts);
}
std::string packed(igtl::MessageBase& m) {
  m.Pack();
  return std::string(static_cast<const char*>(m.GetPackPointer()), static_cast<std::size_t>(m.GetPackSize()));
}
// A polyline through the points [mm] as one POLYDATA line cell.
std::string polyline(const char* device, const std::vector<Eigen::Vector3f>& p, std::int64_t utime_us) {
  igtl::PolyDataMessage::Pointer m = igtl::PolyDataMessage::New();
  m->SetDeviceName(device);
  igtl::PolyDataPointArray::Pointer pts = igtl::PolyDataPointArray::New();
  std::vector<igtlUint32> ids;
  ids.reserve(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    pts->AddPoint(p[i].x(), p[i].y(), p[i].z());
    ids.push_back(static_cast<igtlUint32>(i));
  }
  m->SetPoints(pts);
  if (p.size() >= 2) {
    igtl::PolyDataCellArray::Pointer lines = igtl::PolyDataCellArray::New();
    lines->AddCell(static_cast<int>(ids.size()), ids.data());
    m->SetLines(lines);
  }
  stamp(*m, utime_us);
  return packed(*m);
}
}  // namespace

void validate_registration(const Eigen::Matrix4d& m, const std::string& key) {
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const bool finite = m.allFinite();
  const double orth = finite ? (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() : 1.0;
  if (!finite || orth > 1e-6 || std::abs(r.determinant() - 1.0) > 1e-6)
    throw ConfigError(key + ": the rotation must be orthonormal with determinant +1 (within 1e-6): a rigid registration");
  if (m.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) throw ConfigError(key + ": the last row must be 0 0 0 1");
  if (m.col(3).head<3>().cwiseAbs().maxCoeff() > 1e4) throw ConfigError(key + ": the translation must be within +-10000 mm");
}

IgtlConfig load_igtl_config(const std::string& file) {
  const config::ConfigFile f = config::read_config_file(file, "pbn-igtl configuration");
  const toml::table root = config::parse_toml(f.text, file);
  config::Reader r(root, file);
  r.check_keys(root, "", {"igtl"});
  IgtlConfig c;
  const toml::table* t = r.table("igtl", {"port", "lcm_url", "registration", "max_clients", "max_body_kb", "max_queued_kb"});
  double v = 0;
  if (r.number(t, "igtl", "port", v, 0, 65535)) c.port = static_cast<int>(v);
  r.string(t, "igtl", "lcm_url", c.lcm_url, {});
  double m[16];
  if (r.numbers(t, "igtl", "registration", m, 16, -1e4, 1e4)) {
    for (int i = 0; i < 16; ++i) c.registration_mm(i / 4, i % 4) = m[i];
    validate_registration(c.registration_mm, file + ": igtl.registration");
  }
  if (r.number(t, "igtl", "max_clients", v, 1, 256)) c.max_clients = static_cast<int>(v);
  if (r.number(t, "igtl", "max_body_kb", v, 1, 65536)) c.max_body_bytes = static_cast<std::size_t>(v * 1024);
  if (r.number(t, "igtl", "max_queued_kb", v, 64, 1048576)) c.max_queued_bytes = static_cast<std::size_t>(v * 1024);
  return c;
}

IgtlServer::~IgtlServer() {
  for (Client& c : clients_) ::close(c.fd);
  if (listen_fd_ >= 0) ::close(listen_fd_);
}

void IgtlServer::open(const IgtlConfig& cfg) {
  validate_registration(cfg.registration_mm, "igtl.registration");
  cfg_ = cfg;
  reg_inverse_ = cfg.registration_mm.inverse();
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  const int one = 1;
  ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_ANY);
  a.sin_port = htons(static_cast<std::uint16_t>(cfg.port));
  if (listen_fd_ < 0 || ::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_fd_, 16) != 0)
    throw std::runtime_error("pbn-igtl: cannot listen on TCP port " + std::to_string(cfg.port) + ": " + std::strerror(errno));
  socklen_t len = sizeof a;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
}

Eigen::Vector3d IgtlServer::to_image_mm(const Eigen::Vector3d& p_m) const {
  return (cfg_.registration_mm * (Eigen::Vector4d() << p_m * units::m_to_mm(1.0), 1.0).finished()).head<3>();
}
Eigen::Vector3d IgtlServer::from_image_mm(const Eigen::Vector3d& p_mm) const {
  return (reg_inverse_ * (Eigen::Vector4d() << p_mm, 1.0).finished()).head<3>() * units::mm_to_m(1.0);
}

bool IgtlServer::service(int timeout_ms, int extra_fd) {
  std::vector<pollfd> fds;
  fds.reserve(clients_.size() + 2);
  fds.push_back({listen_fd_, POLLIN, 0});
  for (const Client& c : clients_) fds.push_back({c.fd, static_cast<short>(POLLIN | (c.out.empty() ? 0 : POLLOUT)), 0});
  if (extra_fd >= 0) fds.push_back({extra_fd, POLLIN, 0});
  if (::poll(fds.data(), fds.size(), timeout_ms) < 0) return false;
  const std::size_t n_clients = clients_.size();
  for (std::size_t i = 0; i < n_clients; ++i) {
    const short ev = fds[i + 1].revents;
    if (ev & (POLLIN | POLLHUP | POLLERR)) read_client(clients_[i]);
    if ((ev & POLLOUT) && !clients_[i].close) write_client(clients_[i]);
  }
  for (std::size_t i = 0; i < clients_.size();) {
    if (clients_[i].close) {
      ::close(clients_[i].fd);
      ++n_.clients_closed;
      clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
    } else {
      ++i;
    }
  }
  if (fds[0].revents & POLLIN) accept_clients();
  return extra_fd >= 0 && (fds.back().revents & POLLIN);
}

void IgtlServer::accept_clients() {
  for (;;) {
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;
    if (static_cast<int>(clients_.size()) >= cfg_.max_clients) {
      ++n_.clients_refused;
      ::close(fd);
      continue;
    }
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);  // a pose is small and must not wait for the next
    clients_.push_back(Client{fd, {}, {}, false});
    ++n_.clients_accepted;
    if (!path_message_.empty()) queue(clients_.back(), path_message_);
  }
}

void IgtlServer::queue(Client& c, const std::string& bytes) {
  if (c.close) return;
  if (c.out.size() + bytes.size() > cfg_.max_queued_bytes) {  // it does not read: it would hold the others' memory
    ++n_.clients_dropped_slow;
    c.close = true;
    return;
  }
  c.out += bytes;
  write_client(c);
}

void IgtlServer::write_client(Client& c) {
  while (!c.out.empty()) {
    const ssize_t k = ::send(c.fd, c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (k > 0) {
      n_.bytes_sent += k;
      c.out.erase(0, static_cast<std::size_t>(k));
    } else {
      if (k < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) return;
      c.close = true;
      return;
    }
  }
}

void IgtlServer::broadcast(const std::string& bytes) {
  for (Client& c : clients_) queue(c, bytes);
}

void IgtlServer::read_client(Client& c) {
  char buf[65536];
  for (;;) {
    const ssize_t k = ::recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
    if (k == 0 || (k < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
      c.close = true;  // gone, possibly mid-message: what it had sent of it is dropped
      return;
    }
    if (k < 0) break;
    c.in.append(buf, static_cast<std::size_t>(k));
    while (c.in.size() >= kHeaderBytes) {
      // The body size, big-endian at byte 42 (after version, type, device and time stamp), read
      // here: the library's GetBodySizeToRead() is an int and would wrap a hostile 64-bit size.
      std::uint64_t body = 0;
      for (int b = 0; b < 8; ++b) body = (body << 8) | static_cast<unsigned char>(c.in[42 + static_cast<std::size_t>(b)]);
      if (body > cfg_.max_body_bytes) {
        ++n_.refused_size;
        c.close = true;
        return;
      }
      if (c.in.size() < kHeaderBytes + body) break;
      handle_message(c.in.substr(0, kHeaderBytes), c.in.substr(kHeaderBytes, body));
      c.in.erase(0, kHeaderBytes + body);
    }
  }
}

void IgtlServer::handle_message(const std::string& header, const std::string& body) {
  ++n_.received;
  igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
  h->InitPack();
  std::memcpy(h->GetPackPointer(), header.data(), kHeaderBytes);
  h->Unpack();
  const std::string type = h->GetDeviceType(), device = h->GetDeviceName();
  igtl::MessageBase::Pointer msg;
  igtl::PointMessage::Pointer point;
  igtl::TransformMessage::Pointer transform;
  if (type == "POINT") msg = point = igtl::PointMessage::New();
  if (type == "TRANSFORM") msg = transform = igtl::TransformMessage::New();
  if (!msg) {
    ++n_.refused_type;
    return;
  }
  msg->SetMessageHeader(h);
  msg->AllocatePack();
  if (!body.empty()) std::memcpy(msg->GetPackBodyPointer(), body.data(), body.size());
  if (!(msg->Unpack(1) & igtl::MessageHeader::UNPACK_BODY)) {  // CRC-64 of the body, or a body its type cannot hold
    ++n_.refused_crc;
    return;
  }
  if (device != kTarget) {
    ++n_.refused_device;
    return;
  }
  Eigen::Vector3d p_mm;
  if (point) {
    if (point->GetNumberOfPointElement() < 1) {
      ++n_.refused_crc;
      return;
    }
    igtl::PointElement::Pointer e;
    point->GetPointElement(0, e);
    igtlFloat32 x = 0, y = 0, z = 0;
    e->GetPosition(x, y, z);
    p_mm = Eigen::Vector3d(x, y, z);
  } else {
    igtl::Matrix4x4 m;
    transform->GetMatrix(m);
    p_mm = Eigen::Vector3d(m[0][3], m[1][3], m[2][3]);
  }
  if (!p_mm.allFinite()) {
    ++n_.refused_crc;
    return;
  }
  ++n_.targets_received;
  if (on_target) on_target(from_image_mm(p_mm));
}

void IgtlServer::send_shape(const NeedleShapeView& s) {
  if (clients_.empty()) return;
  igtl::TransformMessage::Pointer t = igtl::TransformMessage::New();
  t->SetDeviceName("pbn_tip");
  Eigen::Matrix4d pose_mm = s.tip_pose_m;
  pose_mm.col(3).head<3>() *= units::m_to_mm(1.0);
  const Eigen::Matrix4d ras = cfg_.registration_mm * pose_mm;
  igtl::Matrix4x4 m;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) m[i][j] = static_cast<float>(ras(i, j));
  t->SetMatrix(m);
  stamp(*t, s.utime_us);
  broadcast(packed(*t));
  ++n_.transforms;
  std::vector<Eigen::Vector3f> p(static_cast<std::size_t>(std::max(0, s.num_points)));
  for (int i = 0; i < s.num_points; ++i)
    p[static_cast<std::size_t>(i)] = to_image_mm(Eigen::Map<const Eigen::Vector3d>(s.points_m + 3 * i)).cast<float>();
  broadcast(polyline("pbn_needle", p, s.utime_us));
  ++n_.polydata;
}

void IgtlServer::set_path(const std::vector<Eigen::Vector3d>& points_m, std::int64_t utime_us) {
  std::vector<Eigen::Vector3f> p;
  p.reserve(points_m.size());
  for (const Eigen::Vector3d& q : points_m) p.push_back(to_image_mm(q).cast<float>());
  path_message_ = polyline("pbn_path", p, utime_us);
  broadcast(path_message_);
  if (!clients_.empty()) ++n_.polydata;
}

void IgtlServer::send_target(const Eigen::Vector3d& p_m, std::int64_t utime_us) {
  if (clients_.empty()) return;
  igtl::PointMessage::Pointer m = igtl::PointMessage::New();
  m->SetDeviceName(kTarget);
  igtl::PointElement::Pointer e = igtl::PointElement::New();
  e->SetName("target");
  e->SetGroupName("pbn");
  e->SetRGBA(255, 64, 0, 255);
  const Eigen::Vector3f q = to_image_mm(p_m).cast<float>();
  e->SetPosition(q.x(), q.y(), q.z());
  e->SetRadius(1.0f);
  m->AddPointElement(e);
  stamp(*m, utime_us);
  broadcast(packed(*m));
  ++n_.points;
}

void IgtlServer::send_status(int severity, const std::string& code, const std::string& state, const std::string& text,
                             std::int64_t utime_us) {
  if (clients_.empty()) return;
  igtl::StatusMessage::Pointer m = igtl::StatusMessage::New();
  m->SetDeviceName("pbn_state");
  m->SetCode(severity >= 2 ? igtl::StatusMessage::STATUS_PANICK_MODE : igtl::StatusMessage::STATUS_OK);
  m->SetSubCode(severity);
  m->SetErrorName(code.substr(0, 19).c_str());  // the protocol's 20 bytes, NUL included
  m->SetStatusString((state + ": " + text).c_str());
  stamp(*m, utime_us);
  broadcast(packed(*m));
  ++n_.statuses;
}

void IgtlServer::send_string(const char* device, const std::string& text, std::int64_t utime_us) {
  if (clients_.empty()) return;
  igtl::StringMessage::Pointer m = igtl::StringMessage::New();
  m->SetDeviceName(device);
  m->SetEncoding(3);  // IANA MIBenum 3: US-ASCII
  const std::string t = text.substr(0, 65535);
  m->SetString(t.c_str());
  stamp(*m, utime_us);
  broadcast(packed(*m));
  ++n_.strings;
}

}  // namespace pbn::igtlink
