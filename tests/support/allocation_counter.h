// Counts heap allocations made on this thread while a CountAllocations is alive: per-frame jobs
// must allocate nothing. The replacement global operator new lives in allocation_counter.cpp;
// link that file into a test binary (tests/CMakeLists.txt: handcast_count_allocations) to use it.
#pragma once

namespace handcast::testing {

class CountAllocations {
 public:
  CountAllocations();
  ~CountAllocations();
  CountAllocations(const CountAllocations&) = delete;
  CountAllocations& operator=(const CountAllocations&) = delete;
  int count() const;
};

}  // namespace handcast::testing
