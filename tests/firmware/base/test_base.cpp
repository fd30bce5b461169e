#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "firmware/base/error_text.hpp"
#include "firmware/base/fixed_vector.hpp"
#include "firmware/base/latest_slot.hpp"
#include "firmware/base/reserved_array.hpp"
#include "firmware/base/slot_ring.hpp"
#include "firmware/base/spsc_ring.hpp"
#include "firmware/base/status.hpp"
#include "hal/tof_frame.hpp"

namespace {

fw::Result<int> half(int v) {
  if (v % 2 != 0) return fw::Status::InvalidArg;
  return v / 2;
}

fw::Status chain(int v, int& out) {
  const auto r = half(v);
  FW_TRY(r.status());
  out = r.value();
  return fw::Status::Ok;
}

TEST(Result, CarriesValueOrStatus) {
  const auto a = half(8);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a.value(), 4);
  const auto b = half(7);
  EXPECT_FALSE(b.ok());
  EXPECT_EQ(b.status(), fw::Status::InvalidArg);
  int out = -1;
  EXPECT_EQ(chain(7, out), fw::Status::InvalidArg);
  EXPECT_EQ(out, -1);
  EXPECT_EQ(chain(10, out), fw::Status::Ok);
  EXPECT_EQ(out, 5);
}

TEST(Status, NamesAreStable) {
  EXPECT_STREQ(fw::statusName(fw::Status::Ok), "ok");
  EXPECT_STREQ(fw::statusName(fw::Status::BadData), "bad_data");
  EXPECT_STREQ(fw::statusName(fw::Status::NoSpace), "no_space");
}

TEST(FixedVector, RefusesAndCountsWhenFull) {
  fw::FixedVector<int, 3> v;
  EXPECT_TRUE(v.push(1));
  EXPECT_TRUE(v.push(2));
  EXPECT_TRUE(v.push(3));
  EXPECT_FALSE(v.push(4));
  EXPECT_FALSE(v.push(5));
  EXPECT_EQ(v.size(), 3u);
  EXPECT_EQ(v.dropped(), 2u);
  EXPECT_EQ(v[2], 3);
  v.clear();
  EXPECT_TRUE(v.empty());
}

TEST(FwAssertDeathTest, AbortsWithLocation) {
  fw::FixedVector<int, 1> v;
  EXPECT_DEATH((void)v[0], "FW_ASSERT failed");
}

TEST(LatestSlot, ReaderSeesNothingBeforePublishThenTheNewest) {
  fw::LatestSlot<int> slot;
  EXPECT_FALSE(slot.update());
  EXPECT_EQ(slot.front(), 0);
  slot.publish(1);
  slot.publish(2);
  ASSERT_TRUE(slot.update());
  EXPECT_EQ(slot.front(), 2);  // 1 was overwritten, never torn
  EXPECT_FALSE(slot.update());
  EXPECT_EQ(slot.front(), 2);
  EXPECT_EQ(slot.published(), 2u);
}

// A writer and a reader on two threads: every value read is whole (its two halves agree) and the sequence
// the reader sees never goes backwards; the last value read is the last one published.
TEST(LatestSlot, ConcurrentValuesAreWholeAndMonotonic) {
  struct Pair {
    uint64_t a = 0, b = 0;
    uint64_t pad[6]{};
  };
  fw::LatestSlot<Pair> slot;
  constexpr uint64_t kN = 200000;
  std::thread writer([&] {
    for (uint64_t i = 1; i <= kN; ++i) {
      Pair& p = slot.back();
      p.a = i;
      p.b = ~i;
      slot.publish();
    }
  });
  uint64_t last = 0, torn = 0, backwards = 0;
  while (last < kN) {
    if (!slot.update()) continue;
    const Pair& p = slot.front();
    if (p.b != ~p.a) ++torn;
    if (p.a < last) ++backwards;
    last = p.a;
  }
  writer.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(backwards, 0u);
  EXPECT_EQ(last, kN);
}

TEST(ReservedArray, ReservedOnceThenCopiedIntoItsOwnStorage) {
  fw::ReservedArray<float> a;
  EXPECT_TRUE(a.empty());
  EXPECT_EQ(a.data(), nullptr);
  ASSERT_EQ(a.reserve(1000), fw::Status::Ok);
  EXPECT_EQ(a.size(), 1000u);
  for (float v : a) EXPECT_EQ(v, 0.0f);  // value-initialised
  for (size_t i = 0; i < a.size(); ++i) a[i] = float(i);
  fw::ReservedArray<float> b;
  ASSERT_EQ(b.reserve(2000), fw::Status::Ok);
  const float* storage = b.data();
  b = a;  // into the existing storage: same pointer, same length
  EXPECT_EQ(b.data(), storage);
  EXPECT_EQ(b.size(), 2000u);
  EXPECT_EQ(b[999], 999.0f);
  EXPECT_EQ(b[1000], 0.0f) << "elements past the source's length keep their values";
  const float src[3] = {1, 2, 3};
  EXPECT_EQ(a.copyFrom(src, 3), fw::Status::Ok);
  EXPECT_EQ(a[2], 3.0f);
  fw::ReservedArray<float> small;
  ASSERT_EQ(small.reserve(2), fw::Status::Ok);
  EXPECT_EQ(small.copyFrom(src, 3), fw::Status::NoSpace) << "too small: refused, not overrun";
  EXPECT_EQ(small[0], 0.0f);
}

TEST(TofFrame, ReservedFromTheModeUpToTheCeiling) {
  hal::TofFrame f;
  EXPECT_EQ(f.capacity(), 0u);
  EXPECT_EQ(f.reserve(0, 480), fw::Status::InvalidArg);
  EXPECT_EQ(f.reserve(1281, 721), fw::Status::InvalidArg) << "above cfg::kMaxFramePixels";
  static_assert(cfg::kMaxFramePixels >= 1280u * 720u, "the ceiling holds at least 1280x720");
  ASSERT_EQ(f.reserve(1280, 720), fw::Status::Ok);
  EXPECT_EQ(f.capacity(), 1280u * 720u);
  ASSERT_EQ(f.reserve(640, 480), fw::Status::Ok);
  EXPECT_EQ(f.width, 640);
  EXPECT_EQ(f.height, 480);
  EXPECT_EQ(f.capacity(), 640u * 480u);
  EXPECT_EQ(f.x.size(), 640u * 480u);
  EXPECT_EQ(f.amplitude.size(), 640u * 480u);
  EXPECT_EQ(f.reservedBytes(), 640u * 480u * 22u);  // six planes and the native depth counts
  // A camera without an amplitude stream: the view says so with a null plane.
  EXPECT_NE(f.view().amplitude, nullptr);
  f.has_amplitude = false;
  EXPECT_EQ(f.view().amplitude, nullptr);
  EXPECT_NE(f.view().z, nullptr);
}

TEST(TofFrame, CopyAssignmentCopiesTheFrameIntoExistingPlanes) {
  hal::TofFrame a, b;
  ASSERT_EQ(a.reserve(320, 240), fw::Status::Ok);
  ASSERT_EQ(b.reserve(640, 480), fw::Status::Ok);
  for (uint32_t i = 0; i < a.capacity(); ++i) a.z[i] = 0.5f + float(i % 13), a.amplitude[i] = uint16_t(i);
  a.seq = 7;
  a.has_amplitude = false;
  const float* bz = b.z.data();
  b = a;  // a smaller mode fits a larger reservation
  EXPECT_EQ(b.z.data(), bz);
  EXPECT_EQ(b.capacity(), 640u * 480u);
  EXPECT_EQ(b.width, 320);
  EXPECT_EQ(b.height, 240);
  EXPECT_EQ(b.seq, 7u);
  EXPECT_FALSE(b.has_amplitude);
  EXPECT_EQ(b.z[320u * 240u - 1], a.z[320u * 240u - 1]);
  EXPECT_EQ(b.amplitude[1234], 1234);
}

TEST(LatestSlot, ForEachBufferReservesEveryBufferOrStopsAtTheFirstFailure) {
  auto slot = std::make_unique<fw::LatestSlot<hal::TofFrame>>();
  ASSERT_EQ(slot->forEachBuffer([](hal::TofFrame& f) { return f.reserve(64, 48); }), fw::Status::Ok);
  EXPECT_EQ(slot->back().capacity(), 64u * 48u);
  EXPECT_EQ(slot->front().capacity(), 64u * 48u);
  slot->publish();
  EXPECT_EQ(slot->back().capacity(), 64u * 48u);  // the third buffer
  int calls = 0;
  EXPECT_EQ(slot->forEachBuffer([&](hal::TofFrame&) { return ++calls == 2 ? fw::Status::NoSpace : fw::Status::Ok; }),
            fw::Status::NoSpace);
  EXPECT_EQ(calls, 2);
}

// ---- fw::SpscRing ------------------------------------------------------------------------------------------

TEST(SpscRing, FifoUpToCapacityThenRefusesAndCountsTheDrop) {
  fw::SpscRing<uint32_t, 4> ring;
  EXPECT_EQ(ring.capacity(), 4u);
  uint32_t v = 0;
  EXPECT_FALSE(ring.pop(v));  // empty
  for (uint32_t i = 0; i < 4; ++i) EXPECT_TRUE(ring.push(10 + i));
  EXPECT_EQ(ring.size(), 4u);
  EXPECT_FALSE(ring.push(99));  // full: refused, counted, nothing overwritten
  EXPECT_FALSE(ring.push(98));
  EXPECT_EQ(ring.drops(), 2u);
  for (uint32_t i = 0; i < 4; ++i) {
    ASSERT_TRUE(ring.pop(v));
    EXPECT_EQ(v, 10 + i);
  }
  EXPECT_FALSE(ring.pop(v));
  EXPECT_EQ(ring.size(), 0u);
  EXPECT_TRUE(ring.push(7));  // room again after the pops
  EXPECT_EQ(ring.drops(), 2u);
}

TEST(SpscRing, OrderSurvivesManyTripsRoundTheStorage) {
  // 3 in, 3 out, 5000 times on 4 slots: every index of the storage is reused, at every phase.
  fw::SpscRing<uint32_t, 4> ring;
  uint32_t next_in = 0, next_out = 0, v = 0;
  for (int round = 0; round < 5000; ++round) {
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(ring.push(next_in++));
    for (int i = 0; i < 3; ++i) {
      ASSERT_TRUE(ring.pop(v));
      ASSERT_EQ(v, next_out++);
    }
  }
  EXPECT_EQ(ring.drops(), 0u);
}

TEST(SpscRing, ConcurrentProducerAndConsumerLoseNothingAndKeepOrder) {
  // The producer retries a refused value (counting each refusal); the consumer must see 0, 1, 2, ... with
  // no gap and no repeat, and the ring's drop count must equal the producer's refusals.
  // Few values and a small ring: refusals happen, and the run stays short even on a loaded machine or
  // under emulation (each refusal or empty poll yields the core).
  constexpr uint32_t kValues = 3000;
  fw::SpscRing<uint32_t, 16> ring;
  uint64_t refused = 0;
  std::thread producer([&] {
    for (uint32_t i = 0; i < kValues;) {
      if (ring.push(i)) {
        ++i;
      } else {
        ++refused;
        std::this_thread::yield();
      }
    }
  });
  uint32_t expect = 0, v = 0;
  bool in_order = true;
  while (expect < kValues) {
    if (!ring.pop(v)) {
      std::this_thread::yield();
      continue;
    }
    in_order = in_order && v == expect;
    ++expect;
  }
  producer.join();
  EXPECT_TRUE(in_order);
  EXPECT_FALSE(ring.pop(v));
  EXPECT_EQ(ring.drops(), refused);
}

// ---- fw::ErrorText ---------------------------------------------------------------------------------------

TEST(ErrorText, FailFormatsTheLineRecordsTheStatusAndReturnsIt) {
  fw::ErrorText e;
  EXPECT_TRUE(e.empty());
  EXPECT_EQ(e.status, fw::Status::Ok);
  EXPECT_EQ(fw::fail(&e, fw::Status::BadData, "%s:%d: bad %s", "a.pcd", 11, "DATA"), fw::Status::BadData);
  EXPECT_STREQ(e.c_str(), "a.pcd:11: bad DATA");
  EXPECT_EQ(e.status, fw::Status::BadData);
  EXPECT_EQ(fw::fail(nullptr, fw::Status::IoError, "nobody asked"), fw::Status::IoError);  // no carrier: fine
  e.clear();
  EXPECT_TRUE(e.empty());
  EXPECT_EQ(e.status, fw::Status::Ok);
}

TEST(ErrorText, PrefixAndAppendKeepTheStatusAndALongLineIsCutSafely) {
  fw::ErrorText e;
  (void)e.set(fw::Status::InvalidArg, "line 3: %s", "no value");
  e.prefix("%s: ", "kiosk.toml");
  e.append(" (%d)", 7);
  EXPECT_STREQ(e.text, "kiosk.toml: line 3: no value (7)");
  EXPECT_EQ(e.status, fw::Status::InvalidArg);
  const std::string long_line(1000, 'x');
  (void)e.set(fw::Status::NoSpace, "%s", long_line.c_str());
  EXPECT_EQ(std::strlen(e.text), fw::ErrorText::kCapacity - 1);  // cut, still NUL-terminated
  e.append("more");                                              // a full text takes nothing more
  e.prefix("p: ");
  EXPECT_EQ(std::strlen(e.text), fw::ErrorText::kCapacity - 1);
  EXPECT_EQ(std::strncmp(e.text, "p: xxx", 6), 0);
}

// ---- fw::SlotRing ------------------------------------------------------------------------------------------

TEST(SlotRing, SlotsAreFilledAndReadInPlaceInOrderAndAFullRingRefuses) {
  fw::SlotRing<uint32_t> ring(3);
  EXPECT_EQ(ring.capacity(), 3u);
  EXPECT_EQ(ring.peek(), nullptr);  // empty
  uint32_t* slots[3] = {};
  for (uint32_t i = 0; i < 3; ++i) {
    slots[i] = ring.tryAcquire();
    ASSERT_NE(slots[i], nullptr);
    *slots[i] = 20 + i;
    ring.commit();
  }
  EXPECT_EQ(ring.size(), 3u);
  EXPECT_EQ(ring.tryAcquire(), nullptr);  // full
  for (uint32_t i = 0; i < 3; ++i) {
    uint32_t* s = ring.peek();
    ASSERT_EQ(s, slots[i]);  // the very slot the producer filled: nothing was copied
    EXPECT_EQ(*s, 20 + i);
    ring.release();
  }
  EXPECT_EQ(ring.peek(), nullptr);
  EXPECT_EQ(ring.tryAcquire(), slots[0]);  // capacity 3 (not a power of two): the storage wraps round
}

TEST(SlotRing, ForEachSlotVisitsEverySlotAndStopsAtTheFirstFailure) {
  fw::SlotRing<uint32_t> ring(4);
  uint32_t n = 0;
  EXPECT_EQ(ring.forEachSlot([&](uint32_t& v) {
    v = ++n;
    return fw::Status::Ok;
  }),
            fw::Status::Ok);
  EXPECT_EQ(n, 4u);
  n = 0;
  EXPECT_EQ(ring.forEachSlot([&](uint32_t&) { return ++n == 2 ? fw::Status::NoSpace : fw::Status::Ok; }),
            fw::Status::NoSpace);
  EXPECT_EQ(n, 2u);
}

}  // namespace
