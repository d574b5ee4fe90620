// The executables' allocation rounding (app/process_tuning.cpp): every C++ allocation starts on
// a cache line of its own, so that the objects of two threads never share one.
#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <set>
#include <thread>
#include <vector>

namespace {

constexpr std::uintptr_t kLine = 64;

struct Small {
  double a = 0.0, b = 0.0, c = 0.0;  // 24 bytes: two or three to a line without the rounding
};

// The cache lines that `count` live blocks of sizes 1 to 200 bytes (and as many Small objects)
// cover, allocated on this thread; false where a block starts inside a line.
bool allocate_lines(int count, std::set<std::uintptr_t>& lines,
                    std::vector<std::unique_ptr<char[]>>& keep,
                    std::vector<std::unique_ptr<Small>>& keep_small) {
  bool aligned = true;
  for (int i = 0; i < count; ++i) {
    const std::size_t n = 1 + static_cast<std::size_t>(i) % 200;
    keep.emplace_back(new char[n]);
    keep_small.push_back(std::make_unique<Small>());
    for (const auto* p : {static_cast<const void*>(keep.back().get()),
                          static_cast<const void*>(keep_small.back().get())}) {
      const auto a = reinterpret_cast<std::uintptr_t>(p);
      aligned = aligned && a % kLine == 0;
      lines.insert(a / kLine);
    }
  }
  return aligned;
}

}  // namespace

TEST(ProcessTuning, TwoThreadsObjectsNeverShareACacheLine) {
#ifndef TUBEGUARD_TCMALLOC
  GTEST_SKIP() << "built without tcmalloc (a sanitizer's allocator)";
#else
  std::set<std::uintptr_t> lines[2];
  std::vector<std::unique_ptr<char[]>> keep[2];
  std::vector<std::unique_ptr<Small>> keep_small[2];
  bool aligned[2] = {false, false};
  // Freed blocks of either thread go back to the shared central lists first, so that the two
  // threads then draw from the same spans.
  for (int round = 0; round < 3; ++round) {
    for (int t = 0; t < 2; ++t) keep[t].clear(), keep_small[t].clear(), lines[t].clear();
    std::thread other([&] { aligned[1] = allocate_lines(4000, lines[1], keep[1], keep_small[1]); });
    aligned[0] = allocate_lines(4000, lines[0], keep[0], keep_small[0]);
    other.join();
    EXPECT_TRUE(aligned[0]) << "round " << round;
    EXPECT_TRUE(aligned[1]) << "round " << round;
    std::size_t shared = 0;
    for (const std::uintptr_t l : lines[0]) shared += lines[1].count(l);
    EXPECT_EQ(shared, 0u) << "round " << round << ": cache lines holding both threads' objects";
  }
#endif
}
