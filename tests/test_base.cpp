#include <gtest/gtest.h>

#include <thread>

#include "firmware/base/fixed_vector.hpp"
#include "firmware/base/latest_slot.hpp"
#include "firmware/base/status.hpp"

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
  struct Pair { uint64_t a = 0, b = 0; uint64_t pad[6]{}; };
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

}  // namespace
