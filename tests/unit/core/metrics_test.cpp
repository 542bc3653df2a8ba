#include "core/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <limits>
#include <memory>
#include <thread>

namespace handcast {
namespace {

using Type = MetricsWriter::MetricType;

TEST(Metrics, LabelValuesEscapeBackslashQuoteAndNewline) {
  EXPECT_EQ(EscapeLabelValue(R"(a"b\c)"), R"(a\"b\\c)");
  EXPECT_EQ(EscapeLabelValue("line\nnext"), R"(line\nnext)");
  EXPECT_EQ(EscapeLabelValue(R"(\n)"), R"(\\n)");  // a backslash and an n stay two characters
  EXPECT_EQ(EscapeLabelValue("\\\""), "\\\\\\\"");
  // Everything else is kept: braces, commas, =, #, tabs, UTF-8.
  EXPECT_EQ(EscapeLabelValue("{a=1,b}# \t h\xc3\xa4nd \xf0\x9f\x96\x90"),
            "{a=1,b}# \t h\xc3\xa4nd \xf0\x9f\x96\x90");
  // HELP text escapes backslash and line feed, not quotes.
  EXPECT_EQ(EscapeHelp("say \"hi\"\\\nnow"), "say \"hi\"\\\\\\nnow");
}

TEST(Metrics, InvalidUtf8BecomesReplacementCharacters) {
  const std::string fffd = "\xef\xbf\xbd";
  EXPECT_EQ(EscapeLabelValue("a\xff"
                             "b"),
            "a" + fffd + "b");
  EXPECT_EQ(EscapeLabelValue("\xc0\xaf"), fffd + fffd);             // overlong '/'
  EXPECT_EQ(EscapeLabelValue("\xed\xa0\x80"), fffd + fffd + fffd);  // a surrogate
  EXPECT_EQ(EscapeLabelValue("\xe2\x82"), fffd);                    // truncated: one per subpart
  EXPECT_EQ(EscapeLabelValue("\xe2\x82x"), fffd + "x");
  EXPECT_EQ(EscapeLabelValue("\xf4\x90\x80\x80"), fffd + fffd + fffd + fffd);  // > U+10FFFF
  EXPECT_EQ(EscapeLabelValue("\xf4\x8f\xbf\xbf"), "\xf4\x8f\xbf\xbf");         // U+10FFFF
  EXPECT_EQ(EscapeHelp("\x80"), fffd);
}

TEST(Metrics, NamesFollowTheGrammar) {
  EXPECT_TRUE(IsValidMetricName("handcast_frames_sent_total"));
  EXPECT_TRUE(IsValidMetricName("a:b_c9"));
  EXPECT_TRUE(IsValidMetricName("_x"));
  EXPECT_FALSE(IsValidMetricName(""));
  EXPECT_FALSE(IsValidMetricName("9lives"));
  EXPECT_FALSE(IsValidMetricName("a-b"));
  EXPECT_FALSE(IsValidMetricName("a b"));
  EXPECT_FALSE(IsValidMetricName("x{y=\"1\"} 2\n# TYPE z"));
  EXPECT_TRUE(IsValidLabelName("stream"));
  EXPECT_TRUE(IsValidLabelName("_s1"));
  EXPECT_FALSE(IsValidLabelName("a:b"));
  EXPECT_FALSE(IsValidLabelName("__name__"));
  EXPECT_FALSE(IsValidLabelName("1a"));
  EXPECT_FALSE(IsValidLabelName(""));
}

TEST(Metrics, HelpAndTypeOnceThenTheSamples) {
  MetricsWriter w;
  w.Family("handcast_frames_sent_total", Type::kCounter, "Frames sent.\nPer stream.")
      .Sample(std::uint64_t{3}, {{"stream", "hand"}})
      .Sample(std::uint64_t{4}, {{"stream", "finger"}});
  w.Family("handcast_streams", Type::kGauge, "").Sample(2.0);
  EXPECT_EQ(w.str(),
            "# HELP handcast_frames_sent_total Frames sent.\\nPer stream.\n"
            "# TYPE handcast_frames_sent_total counter\n"
            "handcast_frames_sent_total{stream=\"hand\"} 3\n"
            "handcast_frames_sent_total{stream=\"finger\"} 4\n"
            "# TYPE handcast_streams gauge\n"
            "handcast_streams 2\n");
  EXPECT_EQ(w.misuses(), 0u);
}

TEST(Metrics, HostileLabelValuesAreEscapedInSamples) {
  MetricsWriter w;
  w.Family("handcast_stream_viewers", Type::kGauge, "Viewers.")
      .Sample(1, {{"stream", "x\"} 1\n# TYPE evil counter\nevil{a=\"\\"}, {"lod", "0"}});
  EXPECT_EQ(w.str(),
            "# HELP handcast_stream_viewers Viewers.\n"
            "# TYPE handcast_stream_viewers gauge\n"
            "handcast_stream_viewers{stream=\"x\\\"} 1\\n# TYPE evil counter\\nevil{a=\\\"\\\\\","
            "lod=\"0\"} 1\n");
}

TEST(Metrics, ValuesShortestRoundTripAndIntegersExact) {
  MetricsWriter w;
  w.Family("g", Type::kGauge, "");
  const std::uint64_t big = (std::uint64_t{1} << 53) + 1;  // not a double
  w.Sample(big, {{"k", "u64"}});
  w.Sample(std::numeric_limits<std::uint64_t>::max(), {{"k", "max"}});
  w.Sample(std::int64_t{-42}, {{"k", "i64"}});
  w.Sample(7, {{"k", "int"}});
  w.Sample(std::size_t{8}, {{"k", "size"}});
  w.Sample(0.1, {{"k", "tenth"}});
  w.Sample(1e-4, {{"k", "small"}});
  w.Sample(123456789.0, {{"k", "whole"}});
  w.Sample(std::numeric_limits<double>::infinity(), {{"k", "inf"}});
  w.Sample(-std::numeric_limits<double>::infinity(), {{"k", "-inf"}});
  w.Sample(std::nan(""), {{"k", "nan"}});
  EXPECT_EQ(w.str(),
            "# TYPE g gauge\n"
            "g{k=\"u64\"} 9007199254740993\n"
            "g{k=\"max\"} 18446744073709551615\n"
            "g{k=\"i64\"} -42\n"
            "g{k=\"int\"} 7\n"
            "g{k=\"size\"} 8\n"
            "g{k=\"tenth\"} 0.1\n"
            "g{k=\"small\"} 1e-04\n"
            "g{k=\"whole\"} 123456789\n"
            "g{k=\"inf\"} +Inf\n"
            "g{k=\"-inf\"} -Inf\n"
            "g{k=\"nan\"} NaN\n");
  // Shortest round trip: the text parses back to the same double.
  MetricsWriter v;
  const double third = 1.0 / 3.0;
  v.Single("third", Type::kGauge, "", third);
  const std::string text = v.str();
  EXPECT_EQ(std::stod(text.substr(text.rfind(' ') + 1)), third);
}

TEST(Metrics, SingleIsAFamilyOfOneSample) {
  MetricsWriter w;
  w.Single("handcast_up", Type::kGauge, "1 while serving.", 1)
      .Single("handcast_uptime_seconds", Type::kCounter, "", 2.5);
  EXPECT_EQ(w.Take(),
            "# HELP handcast_up 1 while serving.\n# TYPE handcast_up gauge\nhandcast_up 1\n"
            "# TYPE handcast_uptime_seconds counter\nhandcast_uptime_seconds 2.5\n");
  EXPECT_EQ(w.str(), "");
}

TEST(Metrics, HistogramBucketsCumulativeLeLastAndOrdered) {
  Histogram h({0.25, 0.5, 1.0});
  for (double v : {0.125, 0.25, 0.375, 0.75, 0.75, 3.0}) h.Observe(v);  // on a bound: in it
  h.Observe(std::nan(""));                                              // ignored
  const Histogram::Snapshot s = h.Read();
  EXPECT_EQ(s.cumulative_counts, (std::vector<std::uint64_t>{2, 3, 5}));
  EXPECT_EQ(s.count, 6u);
  EXPECT_EQ(s.sum, 5.25);
  MetricsWriter w;
  w.Family("handcast_tick_seconds", Type::kHistogram, "Tick time.")
      .Histogram(s, {{"stream", "hand"}, {"lod", "1"}})
      .Histogram(Histogram({0.5}).Read());
  EXPECT_EQ(w.str(),
            "# HELP handcast_tick_seconds Tick time.\n"
            "# TYPE handcast_tick_seconds histogram\n"
            "handcast_tick_seconds_bucket{stream=\"hand\",lod=\"1\",le=\"0.25\"} 2\n"
            "handcast_tick_seconds_bucket{stream=\"hand\",lod=\"1\",le=\"0.5\"} 3\n"
            "handcast_tick_seconds_bucket{stream=\"hand\",lod=\"1\",le=\"1\"} 5\n"
            "handcast_tick_seconds_bucket{stream=\"hand\",lod=\"1\",le=\"+Inf\"} 6\n"
            "handcast_tick_seconds_sum{stream=\"hand\",lod=\"1\"} 5.25\n"
            "handcast_tick_seconds_count{stream=\"hand\",lod=\"1\"} 6\n"
            "handcast_tick_seconds_bucket{le=\"0.5\"} 0\n"
            "handcast_tick_seconds_bucket{le=\"+Inf\"} 0\n"
            "handcast_tick_seconds_sum 0\n"
            "handcast_tick_seconds_count 0\n");
}

TEST(Metrics, LatencyBucketsAscendFrom100MicrosecondsTo10Seconds) {
  const auto b = Histogram::LatencyBucketsSeconds();
  ASSERT_GE(b.size(), 10u);
  EXPECT_DOUBLE_EQ(b.front(), 0.0001);
  EXPECT_DOUBLE_EQ(b.back(), 10.0);
  EXPECT_TRUE(std::is_sorted(b.begin(), b.end()));
  EXPECT_TRUE(std::adjacent_find(b.begin(), b.end()) == b.end());
  // A 60 Hz frame budget has a bucket boundary on each side within a factor of 2.
  EXPECT_TRUE(
      std::any_of(b.begin(), b.end(), [](double x) { return x < 1 / 60.0 && x > 1 / 120.0; }));
  EXPECT_TRUE(
      std::any_of(b.begin(), b.end(), [](double x) { return x > 1 / 60.0 && x < 1 / 30.0; }));
}

TEST(Metrics, HistogramLivesInDequesUniquePtrsAndMembers) {
  struct Holder {
    Histogram latency{Histogram::LatencyBucketsSeconds()};
  };
  std::deque<Histogram> per_stream;
  per_stream.emplace_back(std::vector<double>{1.0});
  per_stream.emplace_back(std::vector<double>{2.0});
  auto owned = std::make_unique<Histogram>(std::vector<double>{1.0});
  Holder holder;
  per_stream[1].Observe(1.5);
  owned->Observe(0.5);
  holder.latency.Observe(0.015);
  EXPECT_EQ(per_stream[1].Read().cumulative_counts[0], 1u);
  EXPECT_EQ(owned->Read().count, 1u);
  EXPECT_EQ(holder.latency.Read().cumulative_counts[7], 1u);  // le 0.02
  EXPECT_EQ(holder.latency.Read().cumulative_counts[6], 0u);  // le 0.01
  static_assert(!std::is_copy_constructible_v<Histogram>);
}

TEST(Metrics, ConcurrentObserveFromFourThreadsCountsAndSumsEverything) {
  Histogram h(Histogram::LatencyBucketsSeconds());
  constexpr int kThreads = 4, kEach = 100000;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&h, t] {
      // Multiples of 2^-10 s: every partial sum is exact, so the total is order-independent.
      for (int i = 0; i < kEach; ++i) h.Observe((1 + (i + t) % 8) / 1024.0);
    });
  std::uint64_t reads = 0;
  for (int i = 0; i < 100; ++i) {  // concurrent reads see counts consistent with buckets
    const auto s = h.Read();
    EXPECT_GE(s.count, s.cumulative_counts.back());
    reads += s.count > 0;
  }
  for (auto& t : threads) t.join();
  const auto s = h.Read();
  EXPECT_EQ(s.count, std::uint64_t{kThreads} * kEach);
  EXPECT_EQ(s.cumulative_counts.back(), s.count);
  double expected = 0;
  for (int t = 0; t < kThreads; ++t)
    for (int i = 0; i < kEach; ++i) expected += (1 + (i + t) % 8) / 1024.0;
  EXPECT_EQ(s.sum, expected);
  // 1..8 ms: 1 ms in le=0.001, 2 in 0.002, 3..5 in 0.005, 6..8 in 0.01.
  EXPECT_EQ(s.cumulative_counts[3], s.count / 8);
  EXPECT_EQ(s.cumulative_counts[4], s.count / 4);
  EXPECT_EQ(s.cumulative_counts[5], s.count / 8 * 5);
  EXPECT_EQ(s.cumulative_counts[6], s.count);
  (void)reads;
}

// Misuse asserts in a debug build; in release the writer keeps the exposition valid and counts
// it (EXPECT_DEBUG_DEATH runs the statement in this process in release).
TEST(Metrics, SecondFamilyOfTheSameNameAssertsOrJoinsTheFirst) {
  MetricsWriter w;
  w.Family("a", Type::kCounter, "A.").Sample(1, {{"n", "1"}});
  w.Family("b", Type::kGauge, "B.").Sample(2);
  EXPECT_DEBUG_DEATH(w.Family("a", Type::kCounter, "A again.").Sample(3, {{"n", "2"}}),
                     "written once");
#ifdef NDEBUG
  EXPECT_EQ(w.str(),
            "# HELP a A.\n# TYPE a counter\na{n=\"1\"} 1\na{n=\"2\"} 3\n"
            "# HELP b B.\n# TYPE b gauge\nb 2\n");
  EXPECT_EQ(w.misuses(), 1u);
#endif
}

TEST(Metrics, SampleBeforeAnyFamilyAssertsOrIsDropped) {
  MetricsWriter w;
  EXPECT_DEBUG_DEATH(w.Sample(1.0), "follows MetricsWriter::Family");
#ifdef NDEBUG
  EXPECT_EQ(w.str(), "");
  EXPECT_EQ(w.misuses(), 1u);
#endif
}

TEST(Metrics, BadNamesAssertOrAreDropped) {
  MetricsWriter w;
  EXPECT_DEBUG_DEATH(w.Family("x} 1\n# TYPE y", Type::kGauge, "").Sample(1.0), "metric name");
  EXPECT_DEBUG_DEATH(w.Family("ok", Type::kGauge, "").Sample(1.0, {{"bad-label", "v"}}),
                     "label name");
  EXPECT_DEBUG_DEATH(
      w.Family("h", Type::kHistogram, "").Histogram(Histogram({1.0}).Read(), {{"le", "1"}}),
      "do not include le");
  EXPECT_DEBUG_DEATH(w.Family("d", Type::kGauge, "").Sample(1.0, {{"a", "1"}, {"a", "2"}}),
                     "each label once");
  EXPECT_DEBUG_DEATH(w.Family("c", Type::kCounter, "").Histogram(Histogram({1.0}).Read()),
                     "Histogram\\(\\) writes histogram families");
#ifdef NDEBUG
  // The refused family's sample is a second misuse; each other family is written, empty.
  EXPECT_EQ(w.misuses(), 6u);
  EXPECT_EQ(w.str(), "# TYPE ok gauge\n# TYPE h histogram\n# TYPE d gauge\n# TYPE c counter\n");
#endif
}

}  // namespace
}  // namespace handcast
