// The one Prometheus text-format (exposition format 0.0.4) writer behind every module's /metrics,
// and a lock-free histogram to feed it.
//
//   MetricsWriter w;
//   using T = MetricType;
//   w.Family("handcast_frames_sent_total", T::kCounter, "Frames sent to viewers.");
//   for (const auto& s : streams) w.Sample(s.frames_sent, {{"stream", s.name}});
//   w.Family("handcast_tick_seconds", T::kHistogram, "Time of one stream tick.")
//       .Histogram(tick_seconds.Read(), {{"stream", name}});
//   w.Single("handcast_streams", T::kGauge, "Streams served.", streams.size());
//   reply = {200, std::string(kMetricsContentType), w.Take()};
//
// Label values and help texts are escaped here; callers pass raw bytes (a stream named `a"b\c`
// is fine). Metric and label names are the program's own, so a name outside the grammar is a
// programming error (an assert), as is any other misuse listed at MetricsWriter.
#pragma once

#include <atomic>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

namespace handcast {

// The Content-Type of a MetricsWriter's text.
inline constexpr std::string_view kMetricsContentType = "text/plain; version=0.0.4; charset=utf-8";

// Label value escaping of the text format: backslash → \\, double quote → \", line feed → \n.
// Every other byte is kept, except that bytes which are not valid UTF-8 become U+FFFD (Prometheus
// refuses a whole scrape over one invalid label value; a valid value comes back byte-identical).
std::string EscapeLabelValue(std::string_view value);
// HELP text escaping: backslash → \\, line feed → \n; invalid UTF-8 → U+FFFD as above.
std::string EscapeHelp(std::string_view help);

// The text format's grammar: metric names [a-zA-Z_:][a-zA-Z0-9_:]*; label names
// [a-zA-Z_][a-zA-Z0-9_]* not starting with "__" (reserved for Prometheus itself).
bool IsValidMetricName(std::string_view name);
bool IsValidLabelName(std::string_view name);

// Label name → raw value, written in this order.
using MetricLabels = std::vector<std::pair<std::string, std::string>>;

// Counts of observations in fixed buckets, for a latency or a size. Observe() is lock-free and
// may run on any number of threads at once (atomic bucket counters; the sum is a
// std::atomic<double> added to by compare-and-swap), Read() on any other. A Read() concurrent
// with Observe() calls sees each bucket count exactly and the count consistent with the buckets
// (it is their total), but the sum may include or miss an observation in flight.
//
// Neither copyable nor movable (observers hold references): keep it as a member, in a
// std::unique_ptr or in a std::deque (emplace_back).
class Histogram {
 public:
  struct Snapshot {
    std::vector<double> bounds;                    // the finite upper bounds, ascending
    std::vector<std::uint64_t> cumulative_counts;  // [i]: observations <= bounds[i]
    std::uint64_t count = 0;                       // all observations (the +Inf bucket)
    double sum = 0.0;                              // of all observations
  };

  // `bounds`: strictly ascending finite upper bounds; +Inf is implicit. Anything else is a
  // programming error (an assert); in release the bounds are sorted, non-finite ones and
  // repeats dropped.
  explicit Histogram(std::vector<double> bounds);
  Histogram(const Histogram&) = delete;
  Histogram& operator=(const Histogram&) = delete;

  // Counts `value` in the first bucket whose bound is >= it (+Inf past the last). NaN is
  // ignored (it would make the sum NaN for the rest of the process).
  void Observe(double value);
  Snapshot Read() const;
  const std::vector<double>& bounds() const { return bounds_; }

  // Seconds, 0.1 ms to 10 s in 1-2-5 steps (16 bounds): a 60 Hz frame (16.7 ms) falls between
  // the 10 and 20 ms buckets; network hops, encodes and stalls are spread over the rest.
  static std::vector<double> LatencyBucketsSeconds();

 private:
  std::vector<double> bounds_;
  std::vector<std::atomic<std::uint64_t>> counts_;  // per bucket (not cumulative), +Inf last
  std::atomic<double> sum_{0.0};
};

// The type line of a family (# TYPE).
enum class MetricType { kCounter, kGauge, kHistogram };

// Builds one exposition: families in the order first named, each "# HELP" (when the help is not
// empty) and "# TYPE" once, followed by its samples. Not thread-safe: one writer per scrape.
//
// Misuse, each an assert in a debug build. In release the writer keeps the exposition valid
// and counts the misuse in misuses():
//   - Family() with a name already written: no second header; the samples that follow join the
//     first family's (each family's text is kept apart until str(), so they stay grouped). The
//     first family's type stands.
//   - Sample() / Histogram() before any Family(), or after one refused: the sample is dropped.
//   - A metric or label name outside the grammar: that family (its samples too) or that sample
//     is dropped. So is a sample whose labels repeat a name, a Histogram() whose labels
//     include "le", Sample() on a histogram family and Histogram() on a counter or gauge.
// Samples with the same labels twice in one family are not detected.
class MetricsWriter {
 public:
  using MetricType = handcast::MetricType;

  // Starts (or, see above, returns to) family `name`.
  MetricsWriter& Family(std::string_view name, MetricType type, std::string_view help);

  // A sample of the current counter or gauge family. Doubles in their shortest round-trip form
  // (std::to_chars), +Inf, -Inf, NaN; integers exactly (2^53 + 1 too), never with an exponent.
  MetricsWriter& Sample(double value, const MetricLabels& labels = {});
  MetricsWriter& Sample(std::uint64_t value, const MetricLabels& labels = {});
  // Any other integer type (int, std::int64_t, unsigned, std::size_t...), exactly.
  template <std::integral T>
  requires(!std::same_as<T, bool>) MetricsWriter& Sample(T value, const MetricLabels& labels = {}) {
    if constexpr (std::is_signed_v<T>)
      return SignedSample(static_cast<std::int64_t>(value), labels);
    else
      return Sample(static_cast<std::uint64_t>(value), labels);
  }

  // The current histogram family's series for `labels`: name_bucket{labels...,le="bound"} for
  // each bound and le="+Inf", then name_sum and name_count.
  MetricsWriter& Histogram(const handcast::Histogram::Snapshot& snapshot,
                           const MetricLabels& labels = {});

  // A family of one unlabelled sample: Family(name, type, help).Sample(value).
  template <typename V>
  requires std::is_arithmetic_v<V> MetricsWriter& Single(std::string_view name, MetricType type,
                                                         std::string_view help, V value) {
    return Family(name, type, help).Sample(value);
  }

  // The exposition so far.
  std::string str() const;
  // The exposition; the writer is empty again afterwards (misuses() keeps its count).
  std::string Take();
  // Calls ignored as misuse (see above); 0 in a correct program.
  std::size_t misuses() const { return misuses_; }

 private:
  struct FamilyText {
    std::string name;
    MetricType type;
    std::string text;  // header and samples
  };
  static constexpr std::size_t kNone = static_cast<std::size_t>(-1);

  MetricsWriter& SignedSample(std::int64_t value, const MetricLabels& labels);
  // A counter or gauge sample whose value is already text.
  MetricsWriter& ScalarSample(std::string_view value, const MetricLabels& labels);
  // The current family if it is a histogram (`histogram`) or a counter / gauge (not); otherwise
  // null, and the misuse counted.
  FamilyText* Current(bool histogram);

  std::vector<FamilyText> families_;
  std::unordered_map<std::string, std::size_t> index_;  // name → families_ index
  std::size_t current_ = kNone;
  std::size_t misuses_ = 0;
};

}  // namespace handcast
