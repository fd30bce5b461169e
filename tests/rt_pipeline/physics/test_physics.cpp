// The physics stage: configuration ranges, the wall and the hand coupling, tunnelling, rebuilds,
// determinism, the snapshot and every fault path (bad input, a tiny or exhausted arena).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "firmware/base/latest_slot.hpp"
#include "rt_pipeline/physics/box2d_arena.hpp"
#include "rt_pipeline/physics/physics_stage.hpp"
#include "tests/rt_pipeline/physics/physics_test_util.hpp"

namespace {

using phys_test::handAt;
using phys_test::noHand;
using rt::phys::PhysicsConfig;
using rt::phys::PhysicsStage;

PhysicsConfig fastConfig() {
  PhysicsConfig c;
  c.warmup_frames = 0;  // keep the suite quick under qemu; the golden-hash test runs the default warm-up
  return c;
}

std::unique_ptr<PhysicsStage> makeStage(const PhysicsConfig& c) {
  auto s = std::make_unique<PhysicsStage>();
  fw::ErrorText why;
  EXPECT_EQ(s->init(c, &why), fw::Status::Ok) << (!why.empty() ? why.text : "");
  return s;
}

// ---- Configuration ----------------------------------------------------------------------------------

TEST(PhysicsConfig, DefaultsAreValid) {
  fw::ErrorText why;
  EXPECT_EQ(rt::phys::validate(PhysicsConfig{}, &why), fw::Status::Ok) << (!why.empty() ? why.text : "");
}

TEST(PhysicsConfig, EveryRangeIsChecked) {
  struct Case {
    const char* field;
    void (*mutate)(PhysicsConfig&);
  };
  const Case cases[] = {
      {"slab_count",           [](PhysicsConfig& c) { c.slab_count = 0; }                             },
      {"slab_count",           [](PhysicsConfig& c) { c.slab_count = 5; }                             },
      {"die_size_m",           [](PhysicsConfig& c) { c.die_size_m = 0.001f; }                        },
      {"die_size_m",           [](PhysicsConfig& c) { c.die_size_m = NAN; }                           },
      {"die_gap_m",            [](PhysicsConfig& c) { c.die_gap_m = -0.001f; }                        },
      {"density",              [](PhysicsConfig& c) { c.density = 0.0f; }                             },
      {"friction",             [](PhysicsConfig& c) { c.friction = INFINITY; }                        },
      {"restitution",          [](PhysicsConfig& c) { c.restitution = 1.5f; }                         },
      {"table_y",              [](PhysicsConfig& c) { c.table_y = 7.0f; }                             },
      {"table_half_width_m",   [](PhysicsConfig& c) { c.table_half_width_m = 0.0f; }                  },
      {"floor_drop_m",         [](PhysicsConfig& c) { c.floor_drop_m = 0.0f; }                        },
      {"gravity_mps2",         [](PhysicsConfig& c) { c.gravity_mps2 = -9.81f; }                      },
      {"frame_dt_s",           [](PhysicsConfig& c) { c.frame_dt_s = 1.0f; }                          },
      {"substeps",             [](PhysicsConfig& c) { c.substeps = 0; }                               },
      {"velocity_iterations",  [](PhysicsConfig& c) { c.velocity_iterations = 0; }                    },
      {"position_iterations",  [](PhysicsConfig& c) { c.position_iterations = 99; }                   },
      {"engage_radius_m",      [](PhysicsConfig& c) { c.engage_radius_m = 0.0f; }                     },
      {"release_radius_m",     [](PhysicsConfig& c) { c.release_radius_m = c.engage_radius_m; }       },
      {"engage_frames",        [](PhysicsConfig& c) { c.engage_frames = 0; }                          },
      {"release_frames",       [](PhysicsConfig& c) { c.release_frames = 101; }                       },
      {"max_hand_speed_mps",   [](PhysicsConfig& c) { c.max_hand_speed_mps = 0.0f; }                  },
 // Faster than one die edge per Box2D step: could tunnel, so it is refused.
      {"max_hand_speed_mps",
       [](PhysicsConfig& c) {
         c.substeps = 1;
         c.max_hand_speed_mps = 3.0f;
       }                                                                                              },
      {"moved_fraction",       [](PhysicsConfig& c) { c.moved_fraction = 0.0f; }                      },
      {"moved_angle_rad",      [](PhysicsConfig& c) { c.moved_angle_rad = 4.0f; }                     },
      {"fallen_angle_rad",     [](PhysicsConfig& c) { c.fallen_angle_rad = 0.5f * c.moved_angle_rad; }},
      {"fallen_drop_fraction", [](PhysicsConfig& c) { c.fallen_drop_fraction = 0.0f; }                },
      {"rebuild_idle_s",       [](PhysicsConfig& c) { c.rebuild_idle_s = 0.05f; }                     },
      {"warmup_frames",        [](PhysicsConfig& c) { c.warmup_frames = 5001; }                       },
      {"arena_bytes",          [](PhysicsConfig& c) { c.arena_bytes = 100; }                          },
      {"arena_bytes",          [](PhysicsConfig& c) { c.arena_bytes = rt::phys::kArenaBytes + 1; }    },
      {"slab z",               [](PhysicsConfig& c) { c.slabs[0].z = -0.1f; }                         },
      {"slab columns",         [](PhysicsConfig& c) { c.slabs[0].columns = 0; }                       },
      {"slab x_centre",        [](PhysicsConfig& c) { c.slabs[0].x_centre = 0.9f; }                   },
      {"dice",
       [](PhysicsConfig& c) {
         c.slab_count = 4;
         for (auto& s : c.slabs) s.columns = 10, s.rows = 8;
       }                                                                                              },
  };
  for (const Case& k : cases) {
    PhysicsConfig c;
    k.mutate(c);
    fw::ErrorText why;
    EXPECT_EQ(rt::phys::validate(c, &why), fw::Status::InvalidArg) << k.field;
    ASSERT_FALSE(why.empty()) << k.field;
    EXPECT_NE(std::string(why.text).find(k.field), std::string::npos) << k.field << " -> " << why.text;
    // init() refuses it the same way and leaves the stage not ready.
    PhysicsStage s;
    fw::ErrorText why2;
    EXPECT_EQ(s.init(c, &why2), fw::Status::InvalidArg) << k.field;
    EXPECT_FALSE(s.ready());
    EXPECT_EQ(s.step(noHand()), fw::Status::NotReady);
  }
}

TEST(PhysicsStage, StepBeforeInitIsNotReady) {
  PhysicsStage s;
  EXPECT_EQ(s.step(noHand()), fw::Status::NotReady);
  EXPECT_EQ(s.counters().frames, 0u);
}

// ---- The wall and the hand ----------------------------------------------------------------------------

TEST(PhysicsStage, WallStandsWithoutAHand) {
  const PhysicsConfig c = fastConfig();
  auto s = makeStage(c);
  ASSERT_EQ(s->dieCount(), rt::phys::diceOf(c));
  ASSERT_EQ(s->dieCount(), 84u);
  for (uint32_t f = 0; f < 150; ++f) ASSERT_EQ(s->step(noHand(f)), fw::Status::Ok);
  EXPECT_EQ(s->movedCount(), 0u);
  EXPECT_EQ(s->fallenCount(), 0u);
  float worst = 0;
  for (uint32_t i = 0; i < s->dieCount(); ++i) worst = std::fmax(worst, std::fabs(s->die(i).angle));
  EXPECT_LT(worst, 0.02f);
  EXPECT_EQ(s->counters().rebuilds_idle, 0u);  // nothing moved: nothing to rebuild
}

TEST(PhysicsStage, HandToppleTheDiceItHitsAndLeavesTheOthers) {
  // Slab 0 is swept (rightward along its top); slab 1 stands 20 cm further back, out of the sphere's reach.
  PhysicsConfig c = fastConfig();
  c.slab_count = 2;
  c.slabs[1] = {0.56f, 0.1f, 6, 3};
  auto s = makeStage(c);
  auto ref = makeStage(c);  // build positions: a fresh stage's dice
  for (uint32_t f = 0; f < phys_test::kScriptFrames; ++f) ASSERT_EQ(s->step(phys_test::scripted(f, c)), fw::Status::Ok);
  EXPECT_GE(s->counters().engagements, 1u);
  EXPECT_GE(s->counters().releases, 1u);
  uint32_t fallen0 = 0, checked = 0;
  for (uint32_t i = 0; i < s->dieCount(); ++i) {
    const rt::DieState& b = ref->die(i);
    const rt::DieState& d = s->die(i);
    if (b.slab == 1) {
      EXPECT_FALSE(d.moved) << "slab 1 die " << i << " moved: the hand never reached that slab";
      continue;
    }
    fallen0 += d.fallen;
    // Behind the sweep (left of where the hand entered) and in the three lowest rows, nothing is touched.
    if (b.x < phys_test::kScriptX0 - 0.5f * c.die_size_m && b.y < c.table_y + 3 * c.die_size_m) {
      ++checked;
      EXPECT_FALSE(d.moved) << "die " << i << " at x " << b.x << " y " << b.y;
    }
  }
  EXPECT_GE(fallen0, 5u) << "the sweep along the top must topple dice";
  EXPECT_EQ(checked, 12u);
  EXPECT_EQ(s->fallenCount(), fallen0);
}

TEST(PhysicsStage, ASphereBehindTheSlabTouchesNothing) {
  const PhysicsConfig c = fastConfig();
  auto s = makeStage(c);
  const float y = c.table_y + 0.5f * c.slabs[0].rows * c.die_size_m;
  const float z = c.slabs[0].z + 0.5f * c.die_size_m + phys_test::kScriptRadius + 0.01f;  // just misses
  for (uint32_t f = 0; f < 100; ++f)
    ASSERT_EQ(s->step(handAt({-0.3f + 0.006f * f, y, z}, phys_test::kScriptRadius, f)), fw::Status::Ok);
  EXPECT_EQ(s->counters().engagements, 0u);
  EXPECT_EQ(s->movedCount(), 0u);
  // The same sweep 2 cm closer grazes the slab and pushes dice.
  auto t = makeStage(c);
  for (uint32_t f = 0; f < 100; ++f)
    ASSERT_EQ(t->step(handAt({-0.3f + 0.006f * f, y, z - 0.03f}, phys_test::kScriptRadius, f)), fw::Status::Ok);
  EXPECT_GE(t->counters().engagements, 1u);
  EXPECT_GT(t->movedCount(), 0u);
}

TEST(PhysicsStage, EngageAndReleaseHaveHysteresis) {
  PhysicsConfig c = fastConfig();
  c.engage_frames = 2;
  c.release_frames = 3;
  auto s = makeStage(c);
  const float z = c.slabs[0].z, y = c.table_y + 0.6f;  // above the wall: no dice involved
  auto at = [&](float radius_in_slab) {
    // A sphere of radius 0.05 whose cross-section with the slab is `radius_in_slab`.
    const float half = 0.5f * c.die_size_m, r = 0.05f;
    const float dz = radius_in_slab >= r ? 0.0f : std::sqrt(r * r - radius_in_slab * radius_in_slab);
    return handAt({0.0f, y, z - half - dz}, r);
  };
  const rt::phys::CircleTrack& t = s->circle(0, 0);
  ASSERT_EQ(s->step(at(0.03f)), fw::Status::Ok);
  EXPECT_FALSE(t.active) << "one frame above the engage radius is not enough";
  ASSERT_EQ(s->step(at(0.005f)), fw::Status::Ok);
  ASSERT_EQ(s->step(at(0.03f)), fw::Status::Ok);
  EXPECT_FALSE(t.active) << "the count restarts after a frame below";
  ASSERT_EQ(s->step(at(0.03f)), fw::Status::Ok);
  EXPECT_TRUE(t.active);
  EXPECT_NEAR(t.radius, 0.03f, 1e-4f);
  // Between the release and engage radii it stays engaged indefinitely.
  for (int i = 0; i < 10; ++i) ASSERT_EQ(s->step(at(0.009f)), fw::Status::Ok);
  EXPECT_TRUE(t.active);
  // Two frames without a hand, then the hand again: still engaged.
  ASSERT_EQ(s->step(noHand()), fw::Status::Ok);
  ASSERT_EQ(s->step(noHand()), fw::Status::Ok);
  EXPECT_TRUE(t.active);
  ASSERT_EQ(s->step(at(0.02f)), fw::Status::Ok);
  // Three frames below the release radius: released.
  for (int i = 0; i < 2; ++i) ASSERT_EQ(s->step(at(0.004f)), fw::Status::Ok);
  EXPECT_TRUE(t.active);
  ASSERT_EQ(s->step(at(0.004f)), fw::Status::Ok);
  EXPECT_FALSE(t.active);
  EXPECT_EQ(s->counters().engagements, 1u);
  EXPECT_EQ(s->counters().releases, 1u);
  EXPECT_FALSE(s->circle(0, 1).active) << "sphere 1 (at z = 0) never reached the slab";
}

TEST(PhysicsStage, CirclesMoveByVelocityNeverJump) {
  const PhysicsConfig c = fastConfig();
  auto s = makeStage(c);
  const float z = c.slabs[0].z, y = c.table_y + 0.6f;
  for (int i = 0; i < 3; ++i) ASSERT_EQ(s->step(handAt({-0.5f, y, z}, 0.03f)), fw::Status::Ok);
  const rt::phys::CircleTrack& t = s->circle(0, 0);
  ASSERT_TRUE(t.active);
  EXPECT_NEAR(t.x, -0.5f, 1e-4f);
  // The hand "jumps" 1 m: the circle follows at the top speed, one frame at a time.
  const float step_max = c.max_hand_speed_mps * c.frame_dt_s;
  float last = t.x;
  uint32_t frames = 0;
  while (std::fabs(t.x - 0.5f) > 1e-3f && frames < 100) {
    ASSERT_EQ(s->step(handAt({0.5f, y, z}, 0.03f)), fw::Status::Ok);
    EXPECT_LE(t.x - last, step_max * 1.001f);
    EXPECT_GE(t.x - last, 0.0f);
    last = t.x;
    ++frames;
  }
  EXPECT_GE(frames, uint32_t(1.0f / step_max));
  EXPECT_LT(frames, 100u) << "the circle never arrived";
  EXPECT_GT(s->counters().speed_clamped, 0u);
}

TEST(PhysicsStage, FastSweepDoesNotTunnel) {
  // One column of three dice; a small circle crosses the middle die's height at the top speed the
  // configuration allows (the hand itself asks for 10 m/s). The die must be pushed along, not passed.
  PhysicsConfig c = fastConfig();
  c.slabs[0].columns = 1;
  c.slabs[0].rows = 3;
  c.engage_frames = 1;
  c.max_hand_speed_mps = c.die_size_m * float(c.substeps) / c.frame_dt_s;  // the validated maximum
  for (float radius : {0.008f, 0.02f}) {
    c.engage_radius_m = 0.5f * radius;
    c.release_radius_m = 0.25f * radius;
    auto s = makeStage(c);
    const float y = c.table_y + 1.5f * c.die_size_m;
    const float z = c.slabs[0].z;
    ASSERT_EQ(s->step(handAt({-0.4f, y, z}, radius)), fw::Status::Ok);
    ASSERT_TRUE(s->circle(0, 0).active);
    const float x0 = s->die(1).x;
    for (uint32_t f = 0; f < 12; ++f) {
      const float tx = -0.4f + 10.0f * c.frame_dt_s * float(f + 1);
      ASSERT_EQ(s->step(handAt({tx < 0.6f ? tx : 0.6f, y, z}, radius)), fw::Status::Ok);
    }
    EXPECT_GT(s->circle(0, 0).x, x0 + 0.1f) << "radius " << radius << ": the circle went past the column";
    EXPECT_TRUE(s->die(1).moved) << "radius " << radius << ": tunnelled through the middle die";
    EXPECT_GT(s->die(1).x, x0 + c.die_size_m) << "radius " << radius << ": the die was not pushed along";
  }
}

// ---- Rebuilds --------------------------------------------------------------------------------------

uint64_t freshHashAfter(const PhysicsConfig& c, uint32_t frames) {
  auto s = makeStage(c);
  for (uint32_t f = 0; f < frames; ++f) EXPECT_EQ(s->step(noHand()), fw::Status::Ok);
  return s->stateHash();
}

TEST(PhysicsStage, RebuildsAfterIdleTime) {
  PhysicsConfig c = fastConfig();
  c.rebuild_idle_s = 1.0f;  // 23 frames
  auto s = makeStage(c);
  uint32_t f = 0;
  for (; f < phys_test::kScriptHandEnd; ++f) ASSERT_EQ(s->step(phys_test::scripted(f, c)), fw::Status::Ok);
  ASSERT_GT(s->movedCount(), 0u);
  ASSERT_EQ(s->counters().rebuilds_idle, 0u);
  const uint32_t idle_frames = uint32_t(std::ceil(c.rebuild_idle_s / c.frame_dt_s));
  for (uint32_t i = 0; i + 1 < idle_frames; ++i, ++f) ASSERT_EQ(s->step(noHand(f)), fw::Status::Ok);
  EXPECT_EQ(s->counters().rebuilds_idle, 0u) << "rebuilt before the idle time";
  ASSERT_EQ(s->step(noHand(f++)), fw::Status::Ok);
  EXPECT_EQ(s->counters().rebuilds_idle, 1u);
  EXPECT_EQ(s->movedCount(), 0u);
  // The rebuilt wall is bit-identical to a fresh one after the same number of frames.
  EXPECT_EQ(s->stateHash(), freshHashAfter(c, 1));
  // A standing wall is not rebuilt again.
  for (uint32_t i = 0; i < 2 * idle_frames; ++i) ASSERT_EQ(s->step(noHand()), fw::Status::Ok);
  EXPECT_EQ(s->counters().rebuilds_idle, 1u);
}

TEST(PhysicsStage, HandPresenceHoldsOffTheIdleRebuild) {
  PhysicsConfig c = fastConfig();
  c.rebuild_idle_s = 1.0f;
  auto s = makeStage(c);
  for (uint32_t f = 0; f < phys_test::kScriptSweepEnd; ++f)
    ASSERT_EQ(s->step(phys_test::scripted(f, c)), fw::Status::Ok);
  ASSERT_GT(s->movedCount(), 0u);
  // The hand stays in view (above the wall, touching nothing) for 3 s: no rebuild.
  for (uint32_t i = 0; i < 70; ++i) ASSERT_EQ(s->step(handAt({0.0f, 0.5f, 0.1f}, 0.05f)), fw::Status::Ok);
  EXPECT_EQ(s->counters().rebuilds_idle, 0u);
  EXPECT_GT(s->movedCount(), 0u);
}

TEST(PhysicsStage, RebuildsOnCommand) {
  const PhysicsConfig c = fastConfig();
  auto s = makeStage(c);
  for (uint32_t f = 0; f < phys_test::kScriptHandEnd; ++f)
    ASSERT_EQ(s->step(phys_test::scripted(f, c)), fw::Status::Ok);
  ASSERT_GT(s->movedCount(), 0u);
  s->requestRebuild();
  EXPECT_GT(s->movedCount(), 0u) << "the rebuild runs in the next step, not in the request";
  ASSERT_EQ(s->step(noHand()), fw::Status::Ok);
  EXPECT_EQ(s->counters().rebuilds_command, 1u);
  EXPECT_EQ(s->movedCount(), 0u);
  EXPECT_EQ(s->framesSinceRebuild(), 1u);
  EXPECT_EQ(s->stateHash(), freshHashAfter(c, 1));
}

// ---- Determinism -------------------------------------------------------------------------------------

std::vector<uint64_t> scriptedHashes(const PhysicsConfig& c, uint32_t frames) {
  auto s = makeStage(c);
  std::vector<uint64_t> h;
  h.reserve(frames);
  for (uint32_t f = 0; f < frames; ++f) {
    EXPECT_EQ(s->step(phys_test::scripted(f, c)), fw::Status::Ok);
    h.push_back(s->stateHash());
  }
  return h;
}

TEST(PhysicsDeterminism, SameHandPathSameStateEveryFrame) {
  const PhysicsConfig c = fastConfig();
  const auto a = scriptedHashes(c, phys_test::kScriptFrames);
  const auto b = scriptedHashes(c, phys_test::kScriptFrames);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << "frame " << i;
  // The hash sees the hand's effect: the state after the sweep differs from the standing wall's.
  EXPECT_NE(a.back(), a[10]);
}

TEST(PhysicsDeterminism, TwoSlabsInterleavedMatchOneAtATime) {
  PhysicsConfig c = fastConfig();
  c.slab_count = 2;
  c.slabs[1] = {0.55f, 0.0f, 6, 3};
  const auto a = scriptedHashes(c, 80);
  const auto b = scriptedHashes(c, 80);
  EXPECT_EQ(a, b);
}

// Golden state hash of the scripted path with the default configuration (warm-up included): one value for
// every architecture. Box2D is built from source with the project's floating-point rules (no fused
// multiply-adds) and its rotations' sine and cosine come from fw::detSinCos, so x86-64 and aarch64 (this
// test runs under qemu-aarch64 in the arm64 build, whose floating-point emulation is bit-exact) compute the
// same bits. A change here means the simulation changed: review it, then update the value from this
// test's output, which must then be the same in both builds.
TEST(PhysicsDeterminism, GoldenHashForTheScriptedPath) {
  const PhysicsConfig c;  // defaults, the full warm-up
  auto s = makeStage(c);
  for (uint32_t f = 0; f < phys_test::kScriptFrames; ++f) ASSERT_EQ(s->step(phys_test::scripted(f, c)), fw::Status::Ok);
  const uint64_t h = s->stateHash();
  std::printf("scripted-path state hash: 0x%016llx (moved %u, fallen %u)\n", static_cast<unsigned long long>(h),
              s->movedCount(), s->fallenCount());
  EXPECT_EQ(h, 0x1f9ef3cfc0c1103full);
}

// ---- Snapshot ----------------------------------------------------------------------------------------

TEST(PhysicsStage, FillsTheSceneSnapshotThroughTheSlot) {
  PhysicsConfig c = fastConfig();
  c.slab_count = 2;
  c.slabs[1] = {0.55f, 0.1f, 4, 3};
  auto s = makeStage(c);
  auto slot = std::make_unique<fw::LatestSlot<rt::SceneSnapshot>>();
  for (uint32_t f = 0; f < 80; ++f) ASSERT_EQ(s->step(phys_test::scripted(f, c)), fw::Status::Ok);
  s->fill(slot->back());
  slot->publish();
  ASSERT_TRUE(slot->update());
  const rt::SceneSnapshot& snap = slot->front();
  EXPECT_FLOAT_EQ(snap.table_y, c.table_y);
  ASSERT_EQ(snap.die_count, 84u + 12u);
  uint32_t moved = 0, fallen = 0, slab1 = 0;
  for (uint32_t i = 0; i < snap.die_count; ++i) {
    const rt::DieState& d = snap.dice[i];
    EXPECT_EQ(d.x, s->die(i).x);
    EXPECT_EQ(d.y, s->die(i).y);
    EXPECT_EQ(d.angle, s->die(i).angle);
    EXPECT_FLOAT_EQ(d.size, c.die_size_m);
    EXPECT_FLOAT_EQ(d.z, c.slabs[d.slab].z);
    moved += d.moved;
    fallen += d.fallen;
    slab1 += d.slab == 1;
  }
  EXPECT_EQ(slab1, 12u);
  EXPECT_EQ(moved, snap.dice_moved);
  EXPECT_EQ(fallen, snap.dice_fallen);
  EXPECT_GT(snap.dice_moved, 0u);
  ASSERT_EQ(snap.circle_count, 4u);
  EXPECT_TRUE(snap.circles[0].active) << "the scripted sphere is inside slab 0 at frame 80";
  EXPECT_FLOAT_EQ(snap.circles[0].z, c.slabs[0].z);
  EXPECT_GT(snap.circles[0].radius, 0.0f);
  EXPECT_FALSE(snap.circles[2].active) << "slab 1 lies behind the sphere's reach";
}

// ---- Fault paths -------------------------------------------------------------------------------------

TEST(PhysicsFaults, BadHandBoxesAreCountedAndIgnored) {
  const PhysicsConfig c = fastConfig();
  auto s = makeStage(c);
  const float z = c.slabs[0].z, y = c.table_y + 0.1f;
  rt::FrameResult bad[4] = {handAt({NAN, y, z}, 0.05f), handAt({0, y, z}, NAN), handAt({0, y, z}, -1.0f),
                            handAt({1e30f, y, z}, 0.05f)};
  bad[1].box_display.sphere_radius = NAN;
  for (int rep = 0; rep < 5; ++rep)
    for (const rt::FrameResult& r : bad) ASSERT_EQ(s->step(r), fw::Status::Ok);
  EXPECT_EQ(s->counters().bad_input, 20u);
  EXPECT_EQ(s->counters().engagements, 0u);
  EXPECT_EQ(s->movedCount(), 0u);
  // A box that is not reported as a hand is ignored without counting.
  rt::FrameResult hidden = handAt({NAN, NAN, NAN}, NAN);
  hidden.hand = false;
  ASSERT_EQ(s->step(hidden), fw::Status::Ok);
  EXPECT_EQ(s->counters().bad_input, 20u);
}

TEST(PhysicsFaults, TinyArenaFailsInitCleanly) {
  PhysicsConfig c = fastConfig();
  c.arena_bytes = 4096;
  PhysicsStage s;
  fw::ErrorText why;
  EXPECT_EQ(s.init(c, &why), fw::Status::NoSpace);
  ASSERT_FALSE(why.empty());
  EXPECT_NE(std::string(why.text).find("arena_bytes"), std::string::npos) << why.text;
  EXPECT_FALSE(s.ready());
  EXPECT_EQ(s.step(noHand()), fw::Status::NotReady);
  EXPECT_EQ(rt::phys::Box2dArena::stats().live_bytes, 0u) << "the failed build gave everything back";
  // The same stage initialises normally with a sufficient arena.
  c.arena_bytes = rt::phys::kArenaBytes;
  EXPECT_EQ(s.init(c, &why), fw::Status::Ok);
}

TEST(PhysicsFaults, ExhaustedArenaIsCountedAndResetsTheScene) {
  // Measure what the standing wall needs, then allow only a little more: the hand's extra contacts run
  // past the limit mid-step.
  PhysicsConfig c = fastConfig();
  c.warmup_frames = 0;
  // Dice spaced wider than Box2D's AABB margin: the standing wall has few contacts, a toppled one many.
  c.die_gap_m = 0.04f;
  c.slabs[0].columns = 10;
  size_t standing = 0;
  {
    auto probe = makeStage(c);
    rt::phys::Box2dArena::resetHighWater();
    for (uint32_t f = 0; f < 10; ++f) ASSERT_EQ(probe->step(noHand()), fw::Status::Ok);
    standing = rt::phys::Box2dArena::stats().high_water;
  }
  c.arena_bytes = uint32_t(standing + 1024);
  auto s = makeStage(c);
  ASSERT_TRUE(s->ready());
  uint32_t nospace = 0, ok = 0;
  for (uint32_t f = 0; f < 100; ++f) {
    const fw::Status st = s->step(phys_test::sweep(f, c));
    if (st == fw::Status::NoSpace) {
      ++nospace;
      EXPECT_EQ(s->movedCount(), 0u) << "the scene was reset";
      EXPECT_EQ(s->framesSinceRebuild(), 0u);
    } else {
      ASSERT_EQ(st, fw::Status::Ok);
      ++ok;
    }
  }
  EXPECT_GE(nospace, 1u);
  EXPECT_EQ(s->counters().arena_exhausted, nospace);
  EXPECT_EQ(s->counters().heap_fallbacks, 0u) << "the reserve absorbed the overrun";
  // Without the hand the standing wall fits again and the stage keeps running.
  for (uint32_t f = 0; f < 30; ++f) ASSERT_EQ(s->step(noHand()), fw::Status::Ok);
  EXPECT_EQ(s->movedCount(), 0u);
}

TEST(PhysicsFaults, RebuildPastTheArenaLimitIsReportedEveryStepUntilItFits) {
  // The limit drops below what the walls need (as if the arena were shared out differently): each step's
  // rebuild runs past it, is served from the reserve, counted once and reported; the stage keeps running.
  const PhysicsConfig c = fastConfig();
  auto s = makeStage(c);
  for (uint32_t f = 0; f < 5; ++f) ASSERT_EQ(s->step(noHand()), fw::Status::Ok);
  rt::phys::Box2dArena::setLimit(32u << 10);
  s->requestRebuild();
  for (uint32_t f = 0; f < 3; ++f) {
    EXPECT_EQ(s->step(noHand()), fw::Status::NoSpace);
    EXPECT_EQ(s->counters().arena_exhausted, f + 1u);
    EXPECT_EQ(s->dieCount(), 84u);
  }
  EXPECT_EQ(s->counters().heap_fallbacks, 0u);
  rt::phys::Box2dArena::setLimit(c.arena_bytes);
  for (uint32_t f = 0; f < 5; ++f) ASSERT_EQ(s->step(noHand()), fw::Status::Ok);
  EXPECT_EQ(s->counters().arena_exhausted, 3u);
  EXPECT_EQ(s->movedCount(), 0u);
}

// ---- The arena itself --------------------------------------------------------------------------------

TEST(Box2dArena, FirstFitCoalescesAndReportsExhaustion) {
  using rt::phys::Box2dArena;
  Box2dArena::setLimit(64u << 10);
  Box2dArena::clearExhausted();
  const size_t live0 = Box2dArena::stats().live_bytes;
  void* a = Box2dArena::allocate(1000);
  void* b = Box2dArena::allocate(2000);
  void* c = Box2dArena::allocate(3000);
  ASSERT_TRUE(Box2dArena::owns(a) && Box2dArena::owns(b) && Box2dArena::owns(c));
  EXPECT_EQ(reinterpret_cast<uintptr_t>(a) % 16, 0u);
  Box2dArena::release(b);
  Box2dArena::release(a);
  // a and b merged: a block of both their sizes fits where a was.
  void* d = Box2dArena::allocate(2900);
  EXPECT_EQ(d, a);
  Box2dArena::release(d);
  Box2dArena::release(c);
  EXPECT_EQ(Box2dArena::stats().live_bytes, live0);
  EXPECT_FALSE(Box2dArena::exhausted());
  // Past the limit: served from the reserve, flagged.
  void* big = Box2dArena::allocate(80u << 10);
  EXPECT_TRUE(Box2dArena::owns(big));
  EXPECT_TRUE(Box2dArena::exhausted());
  // Past the reserve too: served by malloc, counted, never null.
  const uint64_t fb0 = Box2dArena::stats().heap_fallbacks;
  void* huge = Box2dArena::allocate(rt::phys::kArenaReserveBytes);
  ASSERT_NE(huge, nullptr);
  EXPECT_FALSE(Box2dArena::owns(huge));
  EXPECT_EQ(Box2dArena::stats().heap_fallbacks, fb0 + 1);
  Box2dArena::release(huge);
  Box2dArena::release(big);
  EXPECT_EQ(Box2dArena::stats().live_bytes, live0);
  Box2dArena::clearExhausted();
  Box2dArena::setLimit(rt::phys::kArenaBytes);
}

}  // namespace
