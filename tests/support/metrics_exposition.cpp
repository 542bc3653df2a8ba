// Writes a MetricsWriter exposition full of hostile label values and help text, and what a
// parser must read back from it, for tests/support/parse_metrics.py (the ctest
// metrics_prometheus_parser):
//
//   metrics_exposition OUT.prom OUT.expect.json
//
// The expectations carry every label value and help text as hex bytes, so "read back" means
// byte-identical, independent of any JSON or text escaping.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/metrics.h"

namespace handcast {
namespace {

using Type = MetricsWriter::MetricType;
using nlohmann::json;

std::string Hex(std::string_view bytes) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (const unsigned char c : bytes) {
    out += digits[c >> 4];
    out += digits[c & 15];
  }
  return out;
}

json HexLabels(const MetricLabels& labels) {
  json out = json::object();
  for (const auto& [name, value] : labels) out[name] = Hex(value);
  return out;
}

// A double as the expectation holds it: a JSON number, or the text format's word for it.
json Value(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  return v;
}

// Stream names as a user, a publisher or a compute node might spell them.
const std::vector<std::string> kHostile = {
    "quote\"inside",
    "back\\slash",
    "ends with a backslash\\",
    "\\\"",
    "\\n is not a newline",
    "line\nfeed",
    "\n",
    "{braces}",
    "a,b",
    "k=v",
    "x=\"y\",z=\"w\"",
    "\"} 1\n# TYPE evil counter\nevil{a=\"",
    "# not a comment",
    "h\xc3\xa4nd \xe2\x9c\x8b \xe6\x97\xa5\xe6\x9c\xac \xf0\x9f\x96\x90",  // händ ✋ 日本 🖐
    "next line \xc2\x85 line separator \xe2\x80\xa8 no-break space \xc2\xa0 BOM \xef\xbb\xbf",
    "  spaced  ",
    "tab\there",
    "",
};

}  // namespace
}  // namespace handcast

int main(int argc, char** argv) {
  using namespace handcast;
  if (argc != 3) {
    std::fprintf(stderr, "usage: metrics_exposition OUT.prom OUT.expect.json\n");
    return 2;
  }
  json families = json::array(), samples = json::array(), histograms = json::array();
  MetricsWriter w;
  const auto family = [&](const std::string& name, Type type, const std::string& help) {
    static const char* kTypes[] = {"counter", "gauge", "histogram"};
    families.push_back(
        {{"name", name}, {"type", kTypes[static_cast<int>(type)]}, {"help_hex", Hex(help)}});
    w.Family(name, type, help);
  };
  const auto sample = [&](const std::string& name, auto value, const MetricLabels& labels) {
    samples.push_back({{"family", families.back()["name"]},
                       {"name", name},
                       {"labels", HexLabels(labels)},
                       {"value", Value(static_cast<double>(value))}});
    w.Sample(value, labels);
  };

  family("handcast_test_frames_total", Type::kCounter,
         "Hostile help: back\\slash, line\nfeed, \"quotes\", {braces}, # and \xe2\x9c\x8b.");
  for (std::size_t i = 0; i < kHostile.size(); ++i)
    sample("handcast_test_frames_total", std::uint64_t{i * 1000 + 1}, {{"stream", kHostile[i]}});

  family("handcast_test_viewers", Type::kGauge, "");
  const double values[] = {0.1,
                           1e-4,
                           -0.0,
                           1.0 / 3.0,
                           1e300,
                           std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity(),
                           std::nan("")};
  for (std::size_t i = 0; i < kHostile.size(); ++i)
    sample("handcast_test_viewers", values[i % std::size(values)],
           {{"stream", kHostile[i]}, {"lod", std::to_string(i % 3)}, {"other", kHostile[0]}});

  // A counter not named *_total: the Python client renames its samples.
  family("handcast_test_events", Type::kCounter, "Events.");
  sample("handcast_test_events", std::uint64_t{7}, {});

  family("handcast_test_tick_seconds", Type::kHistogram, "Tick time \\ per stream.");
  for (std::size_t i = 0; i < kHostile.size(); ++i) {
    Histogram h(Histogram::LatencyBucketsSeconds());
    for (std::size_t k = 0; k <= i; ++k) h.Observe(0.0001 * std::pow(2.2, static_cast<double>(k)));
    const auto snap = h.Read();
    const MetricLabels labels = {{"stream", kHostile[i]}};
    w.Histogram(snap, labels);
    histograms.push_back({{"family", families.back()["name"]},
                          {"labels", HexLabels(labels)},
                          {"bounds", snap.bounds},
                          {"cumulative", snap.cumulative_counts},
                          {"count", snap.count},
                          {"sum", Value(snap.sum)}});
  }

  family("handcast_test_up", Type::kGauge, "1 while serving.");
  sample("handcast_test_up", 1, {});

  if (w.misuses() != 0) {
    std::fprintf(stderr, "metrics_exposition: %zu misuses of MetricsWriter\n", w.misuses());
    return 1;
  }
  for (const char* path : {argv[1], argv[2]}) {
    const auto dir = std::filesystem::path(path).parent_path();
    if (!dir.empty()) std::filesystem::create_directories(dir);
  }
  std::ofstream prom(argv[1], std::ios::binary);
  prom << w.Take();
  std::ofstream expect(argv[2], std::ios::binary);
  expect << json{{"families", families}, {"samples", samples}, {"histograms", histograms}}.dump(2)
         << "\n";
  prom.close();
  expect.close();
  if (!prom || !expect) {
    std::fprintf(stderr, "metrics_exposition: cannot write %s or %s\n", argv[1], argv[2]);
    return 1;
  }
  std::printf("metrics_exposition: wrote %s and %s\n", argv[1], argv[2]);
  return 0;
}
