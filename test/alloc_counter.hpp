#pragma once
// Counts heap allocations in the test binary that includes alloc_counter.cpp: the global
// operator new is replaced; counting is on only inside an AllocationScope.
#include <atomic>
#include <cstddef>

namespace pbn::test {

extern std::atomic<bool> g_count_allocations;
extern std::atomic<std::size_t> g_allocations;

/// Counts the allocations made on any thread while it lives.
class AllocationScope {
 public:
  AllocationScope() {
    g_allocations = 0;
    g_count_allocations = true;
  }
  ~AllocationScope() { g_count_allocations = false; }
  std::size_t count() const { return g_allocations.load(); }
};

}  // namespace pbn::test
