#include "cluster/subjects.h"

#include <nlohmann/json.hpp>
#include <vector>

namespace handcast::cluster {
namespace {

bool Plain(unsigned char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-';
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string Join(std::string_view node, std::string_view stream, std::string_view tail) {
  std::string s = "handcast.";
  s += node;
  s += '.';
  s += SubjectToken(stream);
  s += '.';
  s += tail;
  return s;
}

// The subject's tokens (split at every '.').
std::vector<std::string_view> Tokens(std::string_view subject) {
  std::vector<std::string_view> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = subject.find('.', start);
    parts.push_back(subject.substr(
        start, dot == std::string_view::npos ? std::string_view::npos : dot - start));
    if (dot == std::string_view::npos) break;
    start = dot + 1;
  }
  return parts;
}

// handcast.<node>.<tail>, node-level subjects.
std::string NodeSubject(std::string_view node, std::string_view tail) {
  std::string s = "handcast.";
  s.append(node);
  s += '.';
  s.append(tail);
  return s;
}

}  // namespace

bool ValidNodeName(std::string_view name) {
  if (name.empty() || name.size() > 64) return false;
  for (unsigned char c : name)
    if (!Plain(c)) return false;
  return true;
}

std::string SubjectToken(std::string_view name) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : name) {
    if (Plain(c)) {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (out.empty())
    out.push_back('%');  // the empty name (streams have names; never a missing token)
  return out;
}

std::optional<std::string> NameFromToken(std::string_view token) {
  if (token == "%") return std::string();
  std::string out;
  for (std::size_t i = 0; i < token.size(); ++i) {
    const char c = token[i];
    if (c == '%') {
      if (i + 2 >= token.size()) return std::nullopt;
      const int hi = HexValue(token[i + 1]), lo = HexValue(token[i + 2]);
      if (hi < 0 || lo < 0) return std::nullopt;
      out += static_cast<char>(hi * 16 + lo);
      i += 2;
    } else if (Plain(static_cast<unsigned char>(c))) {
      out += c;
    } else {
      return std::nullopt;
    }
  }
  return out;
}

std::string FrameSubject(std::string_view node, std::string_view stream, int lod) {
  return Join(node, stream, std::to_string(lod) + ".frame");
}
std::string KeyframeSubject(std::string_view node, std::string_view stream, int lod) {
  return Join(node, stream, std::to_string(lod) + ".keyframe");
}
std::string ControlSubject(std::string_view node, std::string_view stream) {
  return Join(node, stream, "control");
}
std::string StateSubject(std::string_view node, std::string_view stream) {
  return Join(node, stream, "state");
}
std::string InterestSubject(std::string_view node) { return NodeSubject(node, "interest"); }
std::string AnnounceSubject(std::string_view node) { return NodeSubject(node, "announce"); }

std::optional<std::string> ParseAnnounceSubject(std::string_view subject) {
  const auto parts = Tokens(subject);
  if (parts.size() != 3 || parts[0] != "handcast" || parts[2] != "announce" ||
      !ValidNodeName(parts[1]))
    return std::nullopt;
  return std::string(parts[1]);
}

std::optional<StateSubjectParts> ParseStateSubject(std::string_view subject) {
  const auto parts = Tokens(subject);
  if (parts.size() != 4 || parts[0] != "handcast" || parts[3] != "state" ||
      !ValidNodeName(parts[1]))
    return std::nullopt;
  auto name = NameFromToken(parts[2]);
  if (!name) return std::nullopt;
  return StateSubjectParts{std::string(parts[1]), std::move(*name)};
}

std::string EncodeInterest(const Interest& interest) {
  nlohmann::json levels = nlohmann::json::array();
  for (const auto& [name, lod] : interest.levels) levels.push_back({name, lod});
  return nlohmann::json{{"edge", interest.edge}, {"levels", levels}}.dump();
}

std::optional<Interest> ParseInterest(std::span<const std::uint8_t> bytes) {
  if (bytes.size() > 1 << 20) return std::nullopt;
  const nlohmann::json j = nlohmann::json::parse(bytes.begin(), bytes.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  const auto edge = j.find("edge");
  const auto levels = j.find("levels");
  if (edge == j.end() || !edge->is_string() || levels == j.end() || !levels->is_array() ||
      levels->size() > kMaxInterestLevels)
    return std::nullopt;
  Interest out;
  out.edge = edge->get<std::string>().substr(0, 128);
  for (const auto& item : *levels) {
    if (!item.is_array() || item.size() != 2 || !item[0].is_string() ||
        !item[1].is_number_integer())
      continue;
    const auto lod = item[1].get<std::int64_t>();
    if (lod < 0 || lod > 255) continue;
    out.levels.emplace_back(item[0].get<std::string>().substr(0, 128), static_cast<int>(lod));
  }
  return out;
}

}  // namespace handcast::cluster
