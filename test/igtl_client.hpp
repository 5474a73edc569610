#pragma once
// What the OpenIGTLink clients of the tests (test_igtl.cpp, igtl_probe.cpp) share: a received
// body unpacked by the library with its CRC-64 checked, and a polyline's length.
#include <cmath>
#include <cstring>
#include <string>

#include <igtlMessageHeader.h>
#include <igtlPolyDataMessage.h>

namespace pbn::test {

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
