// Heap and arena accounting of the physics stage.
//
// This binary links test_alloc_counter_process (tests/alloc_counter), which interposes malloc/calloc/
// realloc/free for the whole process (definitions in the executable take precedence over glibc's for every
// shared library, libstdc++.so included; they forward to glibc's __libc_* entry points), so
// a count here sees allocations that the linker's --wrap cannot: those made inside shared libraries. Box2D's
// own allocations go through b2Alloc_Default, which box2d_arena.cpp defines (the only definition: Box2D is built from source and linked statically); the tests
// check that Box2D really calls it.
#include <gtest/gtest.h>

#include <box2d/box2d.h>

#include <cstdio>
#include <memory>
#include <new>
#include <string>

#include "rt_pipeline/physics/box2d_arena.hpp"
#include "rt_pipeline/physics/physics_stage.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"
#include "tests/rt_pipeline/physics/physics_test_util.hpp"

namespace {

// Every thread's allocations, counted from arm() until disarm() (which returns the count).
using alloc_counter::arm;
uint64_t disarm() {
  alloc_counter::disarm();
  return alloc_counter::count();
}

using rt::phys::Box2dArena;
using rt::phys::PhysicsConfig;
using rt::phys::PhysicsStage;

TEST(PhysicsAlloc, CounterSeesAllocationsInsideSharedLibraries) {
  // operator new lives in libstdc++.so; its call to malloc is a shared library's call.
  arm();
  auto* s = new std::string(200, 'x');
  const uint64_t n = disarm();
  delete s;
  EXPECT_GE(n, 1u) << "malloc interposition does not work here: shared-library allocations are not counted";
}

TEST(PhysicsAlloc, LibBox2dCallsTheExecutablesAllocationHooks) {
  // b2World's constructor and destructor are compiled into the Box2D library: every allocation they make must
  // land in the arena, none in malloc.
  alignas(b2World) static unsigned char storage[sizeof(b2World)];
  const rt::phys::ArenaStats before = Box2dArena::stats();
  arm();
  b2World* w = new (storage) b2World(b2Vec2(0.0f, -10.0f));
  b2BodyDef bd;
  bd.type = b2_dynamicBody;
  b2Body* b = w->CreateBody(&bd);
  b2PolygonShape box;
  box.SetAsBox(1.0f, 1.0f);
  b->CreateFixture(&box, 1.0f);
  w->Step(0.01f, 8, 3);
  const uint64_t heap = disarm();
  const rt::phys::ArenaStats during = Box2dArena::stats();
  w->~b2World();
  const rt::phys::ArenaStats after = Box2dArena::stats();
  EXPECT_GT(during.allocs, before.allocs) << "Box2D did not call the arena's b2Alloc_Default";
  EXPECT_GT(during.live_bytes, before.live_bytes);
  EXPECT_EQ(heap, 0u) << "Box2D allocated from the heap";
  EXPECT_EQ(after.frees - before.frees, during.allocs - before.allocs) << "every block came back";
  EXPECT_EQ(after.live_bytes, before.live_bytes);
}

TEST(PhysicsAlloc, SteadyStateMakesNoHeapAllocation) {
  PhysicsConfig c;  // defaults: the full warm-up sweep
  c.rebuild_idle_s = 1.0f;
  auto s = std::make_unique<PhysicsStage>();
  fw::ErrorText why;
  ASSERT_EQ(s->init(c, &why), fw::Status::Ok) << (!why.empty() ? why.text : "");
  const uint64_t arena_allocs0 = Box2dArena::stats().allocs;
  rt::SceneSnapshot* snap = new rt::SceneSnapshot();
  // Measured: the scripted sweep (engage, topple, release), an idle rebuild, a second sweep into the
  // rebuilt wall, a rebuild on command, and the snapshot fill every frame.
  arm();
  uint32_t f = 0;
  for (; f < phys_test::kScriptFrames + 40; ++f) {
    ASSERT_EQ(s->step(phys_test::scripted(f, c)), fw::Status::Ok);
    s->fill(*snap);
  }
  for (uint32_t g = 0; g < phys_test::kScriptSweepEnd; ++g, ++f) {
    ASSERT_EQ(s->step(phys_test::scripted(g, c)), fw::Status::Ok);
    s->fill(*snap);
  }
  s->requestRebuild();
  for (uint32_t g = 0; g < 5; ++g, ++f) ASSERT_EQ(s->step(phys_test::noHand(f)), fw::Status::Ok);
  const uint64_t heap = disarm();
  delete snap;
  const rt::phys::PhysicsCounters& k = s->counters();
  EXPECT_GE(k.rebuilds_idle, 1u);
  EXPECT_EQ(k.rebuilds_command, 1u);
  EXPECT_GE(k.engagements, 2u);
  EXPECT_EQ(k.arena_exhausted, 0u);
  EXPECT_EQ(k.heap_fallbacks, 0u);
  EXPECT_EQ(heap, 0u) << "heap allocations in the physics steady state";
  const rt::phys::ArenaStats st = Box2dArena::stats();
  std::printf(
      "arena: high water %zu of %zu bytes; %llu Box2D allocations over %u frames after init (all in the "
      "arena); most contacts %u (warm-up %u)\n",
      st.high_water, st.limit, static_cast<unsigned long long>(st.allocs - arena_allocs0), f, k.max_contacts,
      k.warmup_contacts);
}

TEST(PhysicsAlloc, ArenaExhaustionAndResetMakeNoHeapAllocation) {
  PhysicsConfig c;
  c.warmup_frames = 0;
  // Dice spaced wider than Box2D's AABB margin: the standing wall has few contacts, a toppled one many.
  c.die_gap_m = 0.04f;
  c.slabs[0].columns = 10;
  size_t standing = 0;
  {
    auto probe = std::make_unique<PhysicsStage>();
    ASSERT_EQ(probe->init(c), fw::Status::Ok);
    Box2dArena::resetHighWater();
    for (uint32_t f = 0; f < 10; ++f) ASSERT_EQ(probe->step(phys_test::noHand()), fw::Status::Ok);
    standing = Box2dArena::stats().high_water;
  }
  c.arena_bytes = uint32_t(standing + 1024);
  auto s = std::make_unique<PhysicsStage>();
  ASSERT_EQ(s->init(c), fw::Status::Ok);
  arm();
  uint32_t nospace = 0;
  for (uint32_t f = 0; f < 100; ++f) nospace += s->step(phys_test::sweep(f, c)) == fw::Status::NoSpace;
  const uint64_t heap = disarm();
  EXPECT_GE(nospace, 1u);
  EXPECT_EQ(s->counters().arena_exhausted, nospace);
  EXPECT_EQ(heap, 0u);
}

}  // namespace
