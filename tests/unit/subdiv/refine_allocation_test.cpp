// Refine() is a per-frame job: it must not allocate. The global operator new of this test binary
// counts the allocations made while `g_counting` is set (on this thread only).
#include <cstdlib>
#include <new>
#include <vector>

#include <gtest/gtest.h>

#include "mesh/weld.h"
#include "rig/builtin_finger.h"
#include "subdiv/loop_subdivider.h"

namespace {
thread_local bool g_counting = false;
thread_local int g_allocations = 0;
}  // namespace

void* operator new(std::size_t size) {
  if (g_counting) ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
// The nothrow forms too (std::stable_sort's buffer), so every plain delete below frees malloc's.
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  if (g_counting) ++g_allocations;
  return std::malloc(size ? size : 1);
}
void* operator new[](std::size_t size, const std::nothrow_t& tag) noexcept {
  return operator new(size, tag);
}
// Out of line, so GCC does not inline free() into a delete of memory it saw come from new and
// warn about a mismatch (-Wmismatched-new-delete) that is not there.
[[gnu::noinline]] static void Release(void* p) noexcept { std::free(p); }
void operator delete(void* p) noexcept { Release(p); }
void operator delete[](void* p) noexcept { Release(p); }
void operator delete(void* p, std::size_t) noexcept { Release(p); }
void operator delete[](void* p, std::size_t) noexcept { Release(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { Release(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { Release(p); }

namespace handcast {
namespace {

TEST(LoopSubdivider, RefineAllocatesNothing) {
  const TriangleMesh finger = WeldByPosition(MakeBuiltinFinger().mesh).mesh;
  for (int level = 0; level <= 3; ++level) {
    auto s = LoopSubdivider::Create(finger, level);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    std::vector<glm::vec3> fine(s->fine_vertex_count());
    std::vector<float> attr(2 * finger.vertex_count(), 0.5f), fine_attr(2 * s->fine_vertex_count());
    g_allocations = 0;
    g_counting = true;
    s->Refine(finger.positions_m, fine);
    s->RefineAttribute(attr, fine_attr, 2);
    g_counting = false;
    EXPECT_EQ(g_allocations, 0) << "level " << level;
  }
  // The counter works: a vector allocation is seen.
  g_allocations = 0;
  g_counting = true;
  std::vector<int>* probe = new std::vector<int>(10);
  g_counting = false;
  delete probe;
  EXPECT_EQ(g_allocations, 2);
}

}  // namespace
}  // namespace handcast
