// Messages recorded on the real-time path and formatted later: the same text as printf, nothing
// allocated while recording, and nothing cut off however long the message.
#include "pbn/rt/deferred_text.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "alloc_counter.hpp"

namespace pbn::rt {
namespace {

template <typename... A>
std::string printf_of(const char* fmt, A... a) {
  char buf[1024];
  std::snprintf(buf, sizeof buf, fmt, a...);
  return buf;
}

TEST(DeferredText, FormatsLaterExactlyAsPrintfWouldHaveFormattedAtOnce) {
  DeferredText t;
  {
    test::AllocationScope scope;
    t.set("node %d: SDO %s 0x%04X:%02X aborted with 0x%08X (%llu lost, %ld, %zu) %.3f s %g %5.1f%% %c", 2, "read", 0x6502u, 0u, 0x06020000u,
          18446744073709551615ull, -7L, std::size_t{42}, 0.5125, 1e-9, 99.25, 'x');
    EXPECT_EQ(scope.count(), 0u) << "recording allocates nothing";
  }
  EXPECT_EQ(t.str(), printf_of("node %d: SDO %s 0x%04X:%02X aborted with 0x%08X (%llu lost, %ld, %zu) %.3f s %g %5.1f%% %c", 2, "read",
                               0x6502u, 0u, 0x06020000u, 18446744073709551615ull, -7L, std::size_t{42}, 0.5125, 1e-9, 99.25, 'x'));
}

TEST(DeferredText, AStringArgumentIsReadWhenFormattedAndALongMessageIsNotCutOff) {
  static const std::string zone(300, 'z');  // a configuration string outlives the record
  DeferredText t;
  t.set("no-go zone %d (\"%s\"): %.2f mm", 0, zone.c_str(), 1.25);
  const std::string s = t.str();
  EXPECT_EQ(s.size(), std::string("no-go zone 0 (\"\"): 1.25 mm").size() + 300);
  EXPECT_NE(s.find(zone), std::string::npos);
}

TEST(DeferredText, APrefixWithTheNodeComesFirst) {
  DeferredText t;
  auto rec = [&](const char* fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    t.vset_prefixed("node %d: ", 3, fmt, ap);
    va_end(ap);
  };
  rec("heartbeat lost (none for %.3f s)", 0.25);
  EXPECT_EQ(t.str(), "node 3: heartbeat lost (none for 0.250 s)");
}

TEST(DeferredText, UnsupportedConversionsAndTooManyArgumentsEndTheMessageVisibly) {
  DeferredText t;
  t.set("%d %d %d %d %d %d %d %d %d %d %d %d %d %d", 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14);
  EXPECT_EQ(t.str(), "1 2 3 4 5 6 7 8 9 10 11 12 [...]");
  t.set("width %*d", 4, 2);
  EXPECT_EQ(t.str(), "width [...]");
  t.clear();
  EXPECT_TRUE(t.empty());
  EXPECT_EQ(t.str(), "");
}

}  // namespace
}  // namespace pbn::rt
