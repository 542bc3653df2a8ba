#include "latency_histogram.h"

#include <algorithm>
#include <bit>
#include <cmath>

namespace handcast {

namespace {
constexpr std::uint64_t kExact = std::uint64_t{1} << LatencyHistogram::kSubBucketBits;  // 256
constexpr std::uint64_t kHalf = kExact / 2;                                             // 128
}  // namespace

// Values below kExact have a bucket each. Above, a value with highest bit m (m ≥ 8) keeps its
// top 8 bits: shift = m − 7 ≥ 1, top = v >> shift in [128, 255], and the bucket is
// kExact + (shift − 1)·128 + (top − 128); it holds [top << shift, ((top + 1) << shift) − 1].
std::size_t LatencyHistogram::IndexOf(std::uint64_t v) {
  v = std::min(v, kMaxValue);
  if (v < kExact) return static_cast<std::size_t>(v);
  const int m = std::bit_width(v) - 1;
  const int shift = m - (kSubBucketBits - 1);
  const std::uint64_t top = v >> shift;
  return static_cast<std::size_t>(kExact + static_cast<std::uint64_t>(shift - 1) * kHalf +
                                  (top - kHalf));
}

std::uint64_t LatencyHistogram::LowestOf(std::size_t index) {
  if (index < kExact) return index;
  const std::uint64_t i = index - kExact;
  const int shift = static_cast<int>(i / kHalf) + 1;
  const std::uint64_t top = kHalf + i % kHalf;
  return top << shift;
}

std::uint64_t LatencyHistogram::HighestOf(std::size_t index) {
  if (index < kExact) return index;
  const std::uint64_t i = index - kExact;
  const int shift = static_cast<int>(i / kHalf) + 1;
  const std::uint64_t top = kHalf + i % kHalf;
  return ((top + 1) << shift) - 1;
}

void LatencyHistogram::Record(std::uint64_t value_us, std::uint64_t count) {
  if (count == 0) return;
  value_us = std::min(value_us, kMaxValue);
  counts_[IndexOf(value_us)] += count;
  count_ += count;
  sum_ += value_us * count;
  min_ = std::min(min_, value_us);
  max_ = std::max(max_, value_us);
}

void LatencyHistogram::Merge(const LatencyHistogram& other) {
  if (other.count_ == 0) return;
  for (std::size_t i = 0; i < kBucketCount; ++i) counts_[i] += other.counts_[i];
  count_ += other.count_;
  sum_ += other.sum_;
  min_ = std::min(min_, other.min_);
  max_ = std::max(max_, other.max_);
}

void LatencyHistogram::Reset() { *this = LatencyHistogram(); }

std::uint64_t LatencyHistogram::ValueAtPercentile(double percentile) const {
  if (count_ == 0) return 0;
  const double p = std::clamp(percentile, 0.0, 100.0);
  // The rank of the sample asked for, 1-based: at least 1, at most count_.
  const auto rank = std::max<std::uint64_t>(
      1, std::min<std::uint64_t>(count_, static_cast<std::uint64_t>(
                                             std::ceil(p / 100.0 * static_cast<double>(count_)))));
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < kBucketCount; ++i) {
    seen += counts_[i];
    if (seen >= rank) return std::min(HighestOf(i), max_);
  }
  return max_;
}

std::vector<LatencyHistogram::Bucket> LatencyHistogram::Buckets() const {
  std::vector<Bucket> out;
  for (std::size_t i = 0; i < kBucketCount; ++i)
    if (counts_[i] != 0) out.push_back({LowestOf(i), HighestOf(i), counts_[i]});
  return out;
}

}  // namespace handcast
