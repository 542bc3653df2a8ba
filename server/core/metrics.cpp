#include "core/metrics.h"

#include <algorithm>
#include <cassert>
#include <charconv>
#include <cmath>
#include <functional>

namespace handcast {
namespace {

// Appends `s` with the text format's escapes (`quote`: label values also escape "), invalid
// UTF-8 replaced by U+FFFD: one per maximal invalid subpart, as Unicode recommends.
void AppendEscaped(std::string& out, std::string_view s, bool quote) {
  const auto byte = [&](std::size_t i) { return static_cast<unsigned char>(s[i]); };
  std::size_t i = 0;
  while (i < s.size()) {
    const unsigned char b = byte(i);
    if (b < 0x80) {
      if (b == '\\')
        out += "\\\\";
      else if (b == '\n')
        out += "\\n";
      else if (b == '"' && quote)
        out += "\\\"";
      else
        out += static_cast<char>(b);
      ++i;
      continue;
    }
    // The sequence's length and the range of its second byte (the rest are 0x80..0xbf).
    std::size_t length = 0;
    unsigned char lo = 0x80, hi = 0xbf;
    if (b >= 0xc2 && b <= 0xdf) {
      length = 2;
    } else if (b >= 0xe0 && b <= 0xef) {
      length = 3;
      if (b == 0xe0) lo = 0xa0;  // no overlong forms
      if (b == 0xed) hi = 0x9f;  // no surrogates
    } else if (b >= 0xf0 && b <= 0xf4) {
      length = 4;
      if (b == 0xf0) lo = 0x90;  // no overlong forms
      if (b == 0xf4) hi = 0x8f;  // nothing past U+10FFFF
    }
    std::size_t valid = 1;  // bytes of the sequence that fit so far
    if (length) {
      while (valid < length && i + valid < s.size()) {
        const unsigned char c = byte(i + valid);
        if (c < (valid == 1 ? lo : 0x80) || c > (valid == 1 ? hi : 0xbf)) break;
        ++valid;
      }
    }
    if (length && valid == length)
      out.append(s.substr(i, length));
    else
      out += "\xef\xbf\xbd";  // U+FFFD
    i += valid;
  }
}

void AppendDouble(std::string& out, double v) {
  if (std::isnan(v)) {
    out += "NaN";
  } else if (std::isinf(v)) {
    out += v > 0 ? "+Inf" : "-Inf";
  } else {
    char buf[32];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
    out.append(buf, r.ptr);
  }
}

template <typename Int>
void AppendInteger(std::string& out, Int v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

bool NameStart(char c, bool colon) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' || (colon && c == ':');
}
bool NameChar(char c, bool colon) { return NameStart(c, colon) || (c >= '0' && c <= '9'); }

bool ValidName(std::string_view name, bool colon) {
  if (name.empty() || !NameStart(name[0], colon)) return false;
  return std::all_of(name.begin() + 1, name.end(), [&](char c) { return NameChar(c, colon); });
}

// Each label name valid and given once; "le" only outside histograms (Histogram() adds it).
bool LabelsValid(const MetricLabels& labels, bool histogram) {
  for (std::size_t i = 0; i < labels.size(); ++i) {
    const std::string& name = labels[i].first;
    if (!IsValidLabelName(name)) {
      assert(!"a label name matches [a-zA-Z_][a-zA-Z0-9_]* and does not start with __");
      return false;
    }
    if (histogram && name == "le") {
      assert(!"a histogram's labels do not include le (MetricsWriter::Histogram adds it)");
      return false;
    }
    for (std::size_t j = 0; j < i; ++j)
      if (labels[j].first == name) {
        assert(!"a sample's labels name each label once");
        return false;
      }
  }
  return true;
}

// name{labels...,le="…"} value
void AppendSample(std::string& out, std::string_view name, std::string_view suffix,
                  const MetricLabels& labels, std::string_view le, std::string_view value) {
  out += name;
  out += suffix;
  if (!labels.empty() || !le.empty()) {
    char sep = '{';
    for (const auto& [label, label_value] : labels) {
      out += sep;
      out += label;
      out += "=\"";
      AppendEscaped(out, label_value, true);
      out += '"';
      sep = ',';
    }
    if (!le.empty()) {
      out += sep;
      out += "le=\"";
      out += le;
      out += '"';
    }
    out += '}';
  }
  out += ' ';
  out += value;
  out += '\n';
}

const char* TypeName(MetricsWriter::MetricType type) {
  switch (type) {
    case MetricsWriter::MetricType::kCounter:
      return "counter";
    case MetricsWriter::MetricType::kGauge:
      return "gauge";
    case MetricsWriter::MetricType::kHistogram:
      return "histogram";
  }
  return "untyped";
}

}  // namespace

std::string EscapeLabelValue(std::string_view value) {
  std::string out;
  out.reserve(value.size());
  AppendEscaped(out, value, true);
  return out;
}

std::string EscapeHelp(std::string_view help) {
  std::string out;
  out.reserve(help.size());
  AppendEscaped(out, help, false);
  return out;
}

bool IsValidMetricName(std::string_view name) { return ValidName(name, true); }

bool IsValidLabelName(std::string_view name) {
  return ValidName(name, false) && name.substr(0, 2) != "__";
}

// --- Histogram ---

Histogram::Histogram(std::vector<double> bounds) : bounds_(std::move(bounds)) {
  assert(std::all_of(bounds_.begin(), bounds_.end(), [](double b) { return std::isfinite(b); }) &&
         "a histogram's bounds are finite");
  assert(std::adjacent_find(bounds_.begin(), bounds_.end(), std::greater_equal<>()) ==
             bounds_.end() &&
         "a histogram's bounds are strictly ascending");
  std::erase_if(bounds_, [](double b) { return !std::isfinite(b); });
  std::sort(bounds_.begin(), bounds_.end());
  bounds_.erase(std::unique(bounds_.begin(), bounds_.end()), bounds_.end());
  counts_ = std::vector<std::atomic<std::uint64_t>>(bounds_.size() + 1);
}

void Histogram::Observe(double value) {
  if (std::isnan(value)) return;
  const auto bucket = static_cast<std::size_t>(
      std::lower_bound(bounds_.begin(), bounds_.end(), value) - bounds_.begin());
  counts_[bucket].fetch_add(1, std::memory_order_relaxed);
  sum_.fetch_add(value, std::memory_order_relaxed);
}

Histogram::Snapshot Histogram::Read() const {
  Snapshot s;
  s.bounds = bounds_;
  s.cumulative_counts.reserve(bounds_.size());
  for (std::size_t i = 0; i < counts_.size(); ++i) {
    s.count += counts_[i].load(std::memory_order_relaxed);
    if (i < bounds_.size()) s.cumulative_counts.push_back(s.count);
  }
  s.sum = sum_.load(std::memory_order_relaxed);
  return s;
}

std::vector<double> Histogram::LatencyBucketsSeconds() {
  return {0.0001, 0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02,
          0.05,   0.1,    0.2,    0.5,   1.0,   2.0,   5.0,  10.0};
}

// --- MetricsWriter ---

MetricsWriter& MetricsWriter::Family(std::string_view name, MetricType type,
                                     std::string_view help) {
  current_ = kNone;
  if (!IsValidMetricName(name)) {
    assert(!"a metric name matches [a-zA-Z_:][a-zA-Z0-9_:]*");
    ++misuses_;
    return *this;
  }
  const auto [it, created] = index_.try_emplace(std::string(name), families_.size());
  if (!created) {
    assert(!"a metric family is written once (MetricsWriter::Family called twice with its name)");
    ++misuses_;
    current_ = it->second;
    return *this;
  }
  FamilyText& f = families_.emplace_back(FamilyText{std::string(name), type, {}});
  if (!help.empty()) {
    f.text += "# HELP ";
    f.text += name;
    f.text += ' ';
    AppendEscaped(f.text, help, false);
    f.text += '\n';
  }
  f.text += "# TYPE ";
  f.text += name;
  f.text += ' ';
  f.text += TypeName(type);
  f.text += '\n';
  current_ = it->second;
  return *this;
}

MetricsWriter::FamilyText* MetricsWriter::Current(bool histogram) {
  if (current_ == kNone) {
    assert(!"a sample follows MetricsWriter::Family (none yet, or it was refused)");
    ++misuses_;
    return nullptr;
  }
  FamilyText& f = families_[current_];
  if ((f.type == MetricType::kHistogram) != histogram) {
    assert(!"Histogram() writes histogram families, Sample() counters and gauges");
    ++misuses_;
    return nullptr;
  }
  return &f;
}

MetricsWriter& MetricsWriter::ScalarSample(std::string_view value, const MetricLabels& labels) {
  FamilyText* f = Current(false);
  if (!f) return *this;
  if (!LabelsValid(labels, false)) {
    ++misuses_;
    return *this;
  }
  AppendSample(f->text, f->name, "", labels, "", value);
  return *this;
}

MetricsWriter& MetricsWriter::Sample(double value, const MetricLabels& labels) {
  std::string text;
  AppendDouble(text, value);
  return ScalarSample(text, labels);
}

MetricsWriter& MetricsWriter::Sample(std::uint64_t value, const MetricLabels& labels) {
  std::string text;
  AppendInteger(text, value);
  return ScalarSample(text, labels);
}

MetricsWriter& MetricsWriter::SignedSample(std::int64_t value, const MetricLabels& labels) {
  std::string text;
  AppendInteger(text, value);
  return ScalarSample(text, labels);
}

MetricsWriter& MetricsWriter::Histogram(const handcast::Histogram::Snapshot& snapshot,
                                        const MetricLabels& labels) {
  FamilyText* f = Current(true);
  if (!f) return *this;
  if (snapshot.cumulative_counts.size() != snapshot.bounds.size()) {
    assert(!"a histogram snapshot has one cumulative count per bound");
    ++misuses_;
    return *this;
  }
  if (!LabelsValid(labels, true)) {
    ++misuses_;
    return *this;
  }
  std::string le, value;
  for (std::size_t i = 0; i < snapshot.bounds.size(); ++i) {
    le.clear();
    value.clear();
    AppendDouble(le, snapshot.bounds[i]);
    AppendInteger(value, snapshot.cumulative_counts[i]);
    AppendSample(f->text, f->name, "_bucket", labels, le, value);
  }
  value.clear();
  AppendInteger(value, snapshot.count);
  AppendSample(f->text, f->name, "_bucket", labels, "+Inf", value);
  std::string sum;
  AppendDouble(sum, snapshot.sum);
  AppendSample(f->text, f->name, "_sum", labels, "", sum);
  AppendSample(f->text, f->name, "_count", labels, "", value);
  return *this;
}

std::string MetricsWriter::str() const {
  std::size_t size = 0;
  for (const auto& f : families_) size += f.text.size();
  std::string out;
  out.reserve(size);
  for (const auto& f : families_) out += f.text;
  return out;
}

std::string MetricsWriter::Take() {
  std::string out = families_.size() == 1 ? std::move(families_[0].text) : str();
  families_.clear();
  index_.clear();
  current_ = kNone;
  return out;
}

}  // namespace handcast
