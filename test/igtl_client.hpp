#pragma once
// What the OpenIGTLink clients of the tests (test_igtl.cpp, igtl_probe.cpp, igtl_load.cpp) share:
// a whole message read from the socket, its body unpacked by the library with its CRC-64 checked,
// a polyline's length, the wall clock the time stamps are in, and a quantile.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <igtlClientSocket.h>
#include <igtlMessageHeader.h>
#include <igtlPolyDataMessage.h>

namespace pbn::test {

enum class Receipt { kMessage, kNoHeader, kShortBody };
/// One message: its header (unpacked) and the body it announces. kNoHeader: no whole header came
/// (the receive timeout, or the server closed); kShortBody: the body was cut short.
inline Receipt receive_igtl(igtl::ClientSocket::Pointer& s, igtl::MessageHeader::Pointer& h, std::string& body) {
  h = igtl::MessageHeader::New();
  h->InitPack();
  if (s->Receive(h->GetPackPointer(), h->GetPackSize()) != h->GetPackSize()) return Receipt::kNoHeader;
  h->Unpack();
  body.assign(static_cast<std::size_t>(h->GetBodySizeToRead()), '\0');
  if (!body.empty() && s->Receive(&body[0], static_cast<int>(body.size())) != static_cast<int>(body.size())) return Receipt::kShortBody;
  return Receipt::kMessage;
}

/// The wall clock [us since the epoch]: pbn's utime, which pbn-igtl puts in every time stamp.
inline std::int64_t wall_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

/// The q-quantile of sorted values (the element at floor(q n)); -1 when there are none.
inline double quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return -1.0;
  return sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(q * static_cast<double>(sorted.size())))];
}

/// The message of type M from a header and its body; crc_ok: the library's CRC-64 and body check.
template <class M>
typename M::Pointer unpack_igtl(igtl::MessageHeader::Pointer h, const std::string& body, bool& crc_ok) {
  typename M::Pointer m = M::New();
  m->SetMessageHeader(h);
  m->AllocatePack();
  if (!body.empty()) std::memcpy(m->GetPackBodyPointer(), body.data(), body.size());
  crc_ok = (m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY) != 0;
  return m;
}

/// The length of the polyline through the points, in their unit.
inline double polyline_length(igtl::PolyDataPointArray::Pointer p) {
  double len = 0;
  for (int i = 1; i < p->GetNumberOfPoints(); ++i) {
    igtlFloat32 a[3], b[3];
    p->GetPoint(i - 1, a);
    p->GetPoint(i, b);
    len += std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
  }
  return len;
}

}  // namespace pbn::test
