// A log-linear histogram of durations in microseconds, in the manner of HdrHistogram: exact
// below 256 µs, then 128 buckets per power of two, so any value is recorded within 0.8 % of
// itself, from 1 µs to ~3 days, in a fixed 36 KB whatever the number of samples. Percentiles,
// merging (per-second histograms into a run's) and the buckets (for plots) come from it.
// Debian ships no C++ HdrHistogram; this is the small part of it the load tester needs.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace handcast {

class LatencyHistogram {
 public:
  static constexpr int kSubBucketBits = 8;                                  // 256 exact values
  static constexpr std::uint64_t kMaxValue = (std::uint64_t{1} << 38) - 1;  // ~76 hours in µs

  void Record(std::uint64_t value_us, std::uint64_t count = 1);
  void Merge(const LatencyHistogram& other);
  void Reset();

  std::uint64_t count() const { return count_; }
  std::uint64_t min() const { return count_ ? min_ : 0; }
  std::uint64_t max() const { return max_; }
  double mean() const {
    return count_ ? static_cast<double>(sum_) / static_cast<double>(count_) : 0.0;
  }
  // The smallest recorded-equivalent value v such that at least `percentile`% of the samples are
  // ≤ v (the bucket's highest value, never above max()). 0 for an empty histogram.
  std::uint64_t ValueAtPercentile(double percentile) const;

  struct Bucket {
    std::uint64_t low_us, high_us, count;  // values in [low_us, high_us]
  };
  // The non-empty buckets, in increasing order.
  std::vector<Bucket> Buckets() const;

  // Bucket index of a value and the range of values a bucket holds (exposed for tests).
  static std::size_t IndexOf(std::uint64_t value_us);
  static std::uint64_t LowestOf(std::size_t index);
  static std::uint64_t HighestOf(std::size_t index);
  static constexpr std::size_t kBucketCount =
      (std::size_t{1} << kSubBucketBits) +
      (38 - kSubBucketBits) * (std::size_t{1} << (kSubBucketBits - 1));

 private:
  std::array<std::uint64_t, kBucketCount> counts_{};
  std::uint64_t count_ = 0, sum_ = 0, min_ = ~std::uint64_t{0}, max_ = 0;
};

}  // namespace handcast
