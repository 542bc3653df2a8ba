// Refine() is a per-frame job: it must not allocate.
#include <gtest/gtest.h>

#include <vector>

#include "mesh/weld.h"
#include "rig/builtin_finger.h"
#include "subdiv/loop_subdivider.h"
#include "support/allocation_counter.h"

namespace handcast {
namespace {

TEST(LoopSubdivider, RefineAllocatesNothing) {
  const TriangleMesh finger = WeldByPosition(MakeBuiltinFinger().mesh).mesh;
  for (int level = 0; level <= 3; ++level) {
    auto s = LoopSubdivider::Create(finger, level);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    std::vector<glm::vec3> fine(s->fine_vertex_count());
    std::vector<float> attr(2 * finger.vertex_count(), 0.5f), fine_attr(2 * s->fine_vertex_count());
    testing::CountAllocations counter;
    s->Refine(finger.positions_m, fine);
    s->RefineAttribute(attr, fine_attr, 2);
    EXPECT_EQ(counter.count(), 0) << "level " << level;
  }
  // The counter works: a vector allocation is seen.
  int seen = 0;
  std::vector<int>* probe = nullptr;
  {
    testing::CountAllocations counter;
    probe = new std::vector<int>(10);
    seen = counter.count();
  }
  delete probe;
  EXPECT_EQ(seen, 2);
}

}  // namespace
}  // namespace handcast
