// The load tester's histogram against the exact answer of a sorted vector.
#include "latency_histogram.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace handcast {
namespace {

TEST(LatencyHistogram, SmallValuesAreExact) {
  LatencyHistogram h;
  for (std::uint64_t v = 0; v < 256; ++v) h.Record(v);
  EXPECT_EQ(h.count(), 256u);
  EXPECT_EQ(h.min(), 0u);
  EXPECT_EQ(h.max(), 255u);
  EXPECT_EQ(h.ValueAtPercentile(50), 127u);
  EXPECT_EQ(h.ValueAtPercentile(100), 255u);
  EXPECT_EQ(h.ValueAtPercentile(0), 0u);
}

TEST(LatencyHistogram, BucketsTileTheRangeWithoutGapsWithinTheirPrecision) {
  std::uint64_t expected_low = 0;
  for (std::size_t i = 0; i < LatencyHistogram::kBucketCount; ++i) {
    const std::uint64_t lo = LatencyHistogram::LowestOf(i), hi = LatencyHistogram::HighestOf(i);
    ASSERT_EQ(lo, expected_low) << "bucket " << i;
    ASSERT_GE(hi, lo);
    // Relative width below 1/128 above the exact range.
    if (lo >= 256) {
      ASSERT_LE(static_cast<double>(hi - lo + 1) / static_cast<double>(lo), 1.0 / 128.0 + 1e-12)
          << i;
    }
    ASSERT_EQ(LatencyHistogram::IndexOf(lo), i);
    ASSERT_EQ(LatencyHistogram::IndexOf(hi), i);
    expected_low = hi + 1;
  }
  EXPECT_EQ(expected_low, LatencyHistogram::kMaxValue + 1);
  EXPECT_EQ(LatencyHistogram::IndexOf(LatencyHistogram::kMaxValue * 4),
            LatencyHistogram::kBucketCount - 1);
}

TEST(LatencyHistogram, PercentilesWithinPrecisionOfTheSortedTruth) {
  std::mt19937_64 rng(7);
  std::lognormal_distribution<double> dist(std::log(2000.0), 1.0);  // ~2 ms, long tail
  std::vector<std::uint64_t> values;
  LatencyHistogram h;
  for (int i = 0; i < 100000; ++i) {
    const auto v = static_cast<std::uint64_t>(dist(rng));
    values.push_back(v);
    h.Record(v);
  }
  std::sort(values.begin(), values.end());
  for (double p : {1.0, 10.0, 50.0, 90.0, 99.0, 99.9, 99.99, 100.0}) {
    const std::size_t rank =
        std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(p / 100.0 * values.size())));
    const double truth = static_cast<double>(values[rank - 1]);
    const double got = static_cast<double>(h.ValueAtPercentile(p));
    EXPECT_GE(got, truth) << "p" << p;
    EXPECT_LE(got, truth * (1.0 + 1.0 / 128.0) + 1.0) << "p" << p;
  }
  EXPECT_EQ(h.max(), values.back());
  EXPECT_EQ(h.min(), values.front());
}

TEST(LatencyHistogram, MergeEqualsRecordingEverythingInOne) {
  LatencyHistogram a, b, all;
  for (std::uint64_t v = 1; v < 50000; v += 7) (v % 2 ? a : b).Record(v * 3), all.Record(v * 3);
  a.Merge(b);
  EXPECT_EQ(a.count(), all.count());
  EXPECT_EQ(a.max(), all.max());
  EXPECT_EQ(a.min(), all.min());
  EXPECT_DOUBLE_EQ(a.mean(), all.mean());
  for (double p : {50.0, 99.0, 99.9}) EXPECT_EQ(a.ValueAtPercentile(p), all.ValueAtPercentile(p));
  const auto buckets = a.Buckets();
  std::uint64_t n = 0;
  for (const auto& bk : buckets) n += bk.count;
  EXPECT_EQ(n, a.count());
  a.Reset();
  EXPECT_EQ(a.count(), 0u);
  EXPECT_EQ(a.ValueAtPercentile(99), 0u);
}

}  // namespace
}  // namespace handcast
