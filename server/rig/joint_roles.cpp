#include "rig/joint_roles.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <map>
#include <optional>
#include <string_view>

#include "rig/skeleton.h"
#include "rig/webxr_joints.h"

namespace handcast {
namespace {

enum Finger { kThumb, kIndex, kMiddle, kRing, kPinky, kFingers };
enum Segment { kNone = -1, kMetacarpal, kProximal, kIntermediate, kDistal, kTip };

constexpr std::array<const char*, kFingers> kFingerPrefix = {
    "thumb", "index-finger", "middle-finger", "ring-finger", "pinky-finger"};

std::string RoleName(int finger, int segment) {
  static constexpr std::array<const char*, 5> kSegment = {
      "metacarpal", "phalanx-proximal", "phalanx-intermediate", "phalanx-distal", "tip"};
  return std::string(kFingerPrefix[static_cast<std::size_t>(finger)]) + "-" +
         kSegment[static_cast<std::size_t>(segment)];
}

// What one joint's name says.
struct NameInfo {
  HandSide side = HandSide::kUnknown;
  int finger = -1;      // Finger, -1: none
  int segment = kNone;  // explicit Segment
  int ordinal = -1;     // a number or letter after the finger's name, -1: none
  bool hand = false;    // "hand" or "wrist" with no finger
  const char* convention = "name";
};

bool Contains(std::string_view s, std::string_view w) {
  return s.find(w) != std::string_view::npos;
}

NameInfo ReadName(std::string name) {
  NameInfo info;
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::string_view s = name;
  if (const auto colon = s.find_last_of(":|"); colon != std::string_view::npos) {
    if (Contains(s.substr(0, colon), "mixamo")) info.convention = "Mixamo name";
    s.remove_prefix(colon + 1);
  }
  for (std::string_view p : {"def-", "org-", "mch-", "def_", "org_", "mch_"})
    if (s.starts_with(p)) {
      s.remove_prefix(p.size());
      info.convention = "Rigify name";
    }
  // Tokens split at separators; "righthandindex1" keeps its side glued on.
  std::vector<std::string_view> tokens;
  for (std::size_t i = 0; i < s.size();) {
    const std::size_t j = s.find_first_of("._- ", i);
    const std::size_t end = j == std::string_view::npos ? s.size() : j;
    if (end > i) tokens.push_back(s.substr(i, end - i));
    i = end + 1;
  }
  std::vector<std::string_view> rest;
  for (std::string_view t : tokens) {
    if (t == "r" || t == "right" || t == "rt") {
      info.side = HandSide::kRight;
      continue;
    }
    if (t == "l" || t == "left" || t == "lt") {
      info.side = HandSide::kLeft;
      continue;
    }
    if (t.starts_with("right")) {
      info.side = HandSide::kRight;
      t.remove_prefix(5);
    } else if (t.starts_with("left")) {
      info.side = HandSide::kLeft;
      t.remove_prefix(4);
    }
    if (!t.empty()) rest.push_back(t);
  }
  // Leap's Finger_XY: finger digit (0 thumb) then bone (0 metacarpal .. 3 distal).
  for (std::size_t i = 0; i + 1 < rest.size(); ++i)
    if (rest[i] == "finger" && rest[i + 1].size() == 2 && std::isdigit(rest[i + 1][0]) &&
        std::isdigit(rest[i + 1][1])) {
      const int f = rest[i + 1][0] - '0', b = rest[i + 1][1] - '0';
      if (f < kFingers && b <= 3) {
        // Leap's thumb has a zero-length metacarpal; its proximal plays WebXR's metacarpal.
        static constexpr std::array<int, 4> kThumbBone = {kNone, kMetacarpal, kProximal, kDistal};
        info.finger = f;
        info.segment = f == kThumb ? kThumbBone[static_cast<std::size_t>(b)] : b;
        info.convention = "Leap name";
      }
      return info;
    }
  static constexpr std::array<std::pair<const char*, int>, 7> kFingerWords = {{{"thumb", kThumb},
                                                                               {"index", kIndex},
                                                                               {"middle", kMiddle},
                                                                               {"ring", kRing},
                                                                               {"pinky", kPinky},
                                                                               {"pinkie", kPinky},
                                                                               {"little", kPinky}}};
  std::string digits;
  for (std::size_t i = 0; i < rest.size(); ++i) {
    std::string_view t = rest[i];
    for (auto [word, f] : kFingerWords) {
      const auto at = t.find(word);
      if (at == std::string_view::npos) continue;
      info.finger = f;
      std::string_view after = t.substr(at + std::string_view(word).size());
      // Mixamo "handindex1": the finger follows "hand"; the digits after it are the ordinal.
      if (!after.empty() && std::all_of(after.begin(), after.end(), ::isdigit))
        digits = std::string(after);
      t = {};
      break;
    }
    if (t.empty()) continue;
    if (t == "palm" && i + 1 < rest.size() && rest[i + 1].size() <= 2 &&
        std::all_of(rest[i + 1].begin(), rest[i + 1].end(), ::isdigit)) {
      // Rigify's palm.01 .. palm.04: the metacarpals of index .. pinky.
      const int n = std::stoi(std::string(rest[i + 1]));
      if (n >= 1 && n <= 4) {
        info.finger = n;
        info.segment = kMetacarpal;
        info.convention = "Rigify name";
      }
      return info;
    }
    if (Contains(t, "metacarpal") || t == "meta" || t == "mc")
      info.segment = kMetacarpal;
    else if (Contains(t, "proximal"))
      info.segment = kProximal;
    else if (Contains(t, "intermediate") || Contains(t, "medial"))
      info.segment = kIntermediate;
    else if (Contains(t, "distal"))
      info.segment = kDistal;
    else if (t == "tip" || t == "end" || t == "nub" || t == "null" || Contains(t, "end"))
      info.segment = kTip;
    else if (std::all_of(t.begin(), t.end(), ::isdigit) && t.size() <= 2)
      digits = std::string(t);
    else if (t.size() == 1 && t[0] >= 'a' && t[0] <= 'd')
      info.ordinal = t[0] - 'a' + 1;  // Ultraleap's _a, _b, _c
    else if (t == "hand" || t == "wrist" || Contains(t, "wrist") || t.ends_with("hand"))
      info.hand = true;
  }
  if (!digits.empty() && info.ordinal < 0) info.ordinal = std::stoi(digits);
  if (info.finger >= 0) info.hand = false;
  return info;
}

int Depth(const Skeleton& sk, int j) {
  int d = 0;
  for (int p = sk.parents[static_cast<std::size_t>(j)]; p >= 0 && d < 65536;
       p = sk.parents[static_cast<std::size_t>(p)])
    ++d;
  return d;
}

bool IsAncestor(const Skeleton& sk, int a, int j) {
  for (int p = sk.parents[static_cast<std::size_t>(j)]; p >= 0;
       p = sk.parents[static_cast<std::size_t>(p)])
    if (p == a) return true;
  return false;
}

}  // namespace

const char* HandSideName(HandSide side) {
  return side == HandSide::kLeft ? "left" : side == HandSide::kRight ? "right" : "unknown";
}

JointRoles FindJointRoles(const Skeleton& sk) {
  const int n = sk.joint_count();
  JointRoles out;
  out.role.assign(static_cast<std::size_t>(n), "");
  out.how.assign(static_cast<std::size_t>(n), "");
  std::vector<std::string> claimed(static_cast<std::size_t>(n));
  std::vector<std::string> how(static_cast<std::size_t>(n));

  // WebXR names are taken as they are (a rig may mix them with its own: the finger chains below
  // then hold both).
  std::vector<char> webxr(static_cast<std::size_t>(n), 0);
  for (int j = 0; j < n; ++j)
    if (IsWebXrJointName(sk.names[static_cast<std::size_t>(j)])) {
      claimed[static_cast<std::size_t>(j)] = sk.names[static_cast<std::size_t>(j)];
      how[static_cast<std::size_t>(j)] = "WebXR name";
      webxr[static_cast<std::size_t>(j)] = 1;
    }

  auto claim = [&](int j, std::string role, const char* found) {
    if (webxr[static_cast<std::size_t>(j)]) return;  // its own WebXR name wins
    claimed[static_cast<std::size_t>(j)] = std::move(role);
    how[static_cast<std::size_t>(j)] = found;
  };
  const bool named_wrist =
      sk.Find("wrist") >= 0 && webxr[static_cast<std::size_t>(sk.Find("wrist"))];

  if (std::find(webxr.begin(), webxr.end(), 0) != webxr.end()) {
    std::vector<NameInfo> info;
    int right = 0, left = 0;
    for (int j = 0; j < n; ++j) {
      info.push_back(ReadName(sk.names[static_cast<std::size_t>(j)]));
      if (info.back().finger >= 0) {
        right += info.back().side == HandSide::kRight;
        left += info.back().side == HandSide::kLeft;
      }
    }
    out.side = right > left   ? HandSide::kRight
               : left > right ? HandSide::kLeft
                              : HandSide::kUnknown;
    if (right > 0 && left > 0)
      out.problems.push_back(std::string("joints of both hands: the ") + HandSideName(out.side) +
                             " hand's are mapped (" + std::to_string(std::max(right, left)) +
                             " finger joints against " + std::to_string(std::min(right, left)) +
                             ")");
    auto ours = [&](const NameInfo& i) {
      return out.side == HandSide::kUnknown || i.side == HandSide::kUnknown || i.side == out.side;
    };
    // Fingers: the joints naming each, from the wrist out.
    std::array<std::vector<int>, kFingers> chain;
    for (int j = 0; j < n; ++j)
      if (info[static_cast<std::size_t>(j)].finger >= 0 && ours(info[static_cast<std::size_t>(j)]))
        chain[static_cast<std::size_t>(info[static_cast<std::size_t>(j)].finger)].push_back(j);
    for (int f = 0; f < kFingers; ++f) {
      auto& c = chain[static_cast<std::size_t>(f)];
      std::stable_sort(c.begin(), c.end(),
                       [&](int a, int b) { return Depth(sk, a) < Depth(sk, b); });
      // One chain from the wrist out, or the names are ambiguous: no role for any of them.
      bool one_chain = true;
      for (std::size_t i = 1; i < c.size(); ++i)
        one_chain = one_chain && IsAncestor(sk, c[i - 1], c[i]);
      if (!one_chain) {
        std::string names;
        for (int j : c)
          names += (names.empty() ? "'" : ", '") + sk.names[static_cast<std::size_t>(j)] + "'";
        out.problems.push_back(std::string("the ") + kFingerPrefix[static_cast<std::size_t>(f)] +
                               " joints " + names + " are not one chain: given no role");
        continue;
      }
      // Explicit segments stay; ordinals are placed from the distal end back.
      std::vector<int> ordinals;
      int first_ordinal = 1 << 20;
      for (int j : c) {
        const NameInfo& i = info[static_cast<std::size_t>(j)];
        if (i.segment != kNone) {
          claim(j, RoleName(f, i.segment == kIntermediate && f == kThumb ? kDistal : i.segment),
                i.convention);
        } else if (i.ordinal >= 0) {
          ordinals.push_back(j);
          first_ordinal = std::min(first_ordinal, i.ordinal);
        }
      }
      // A leaf after three or more that count from 1 is the end bone (Mixamo's Index4).
      if (ordinals.size() >= 4 && first_ordinal == 1 &&
          (sk.child_count.size() != static_cast<std::size_t>(n) ||
           sk.child_count[static_cast<std::size_t>(ordinals.back())] == 0)) {
        const int tip = ordinals.back();
        ordinals.pop_back();
        claim(tip, RoleName(f, kTip), info[static_cast<std::size_t>(tip)].convention);
      }
      const std::vector<int> segments =
          f == kThumb ? std::vector<int>{kMetacarpal, kProximal, kDistal}
                      : std::vector<int>{kMetacarpal, kProximal, kIntermediate, kDistal};
      // Non-thumb fingers with three ordinals have no metacarpal: proximal .. distal.
      std::size_t k = segments.size();
      for (auto it = ordinals.rbegin(); it != ordinals.rend(); ++it) {
        if (k == 0) break;  // more ordinals than segments: the first ones stay without a role
        --k;
        claim(*it, RoleName(f, segments[k]), info[static_cast<std::size_t>(*it)].convention);
      }
    }
    // The wrist: the nearest joint above the first joint of every finger found.
    std::vector<int> firsts;
    for (const auto& c : chain)
      if (!c.empty()) firsts.push_back(c.front());
    if (!firsts.empty() && !named_wrist) {
      for (int a = sk.parents[static_cast<std::size_t>(firsts.front())]; a >= 0;
           a = sk.parents[static_cast<std::size_t>(a)]) {
        if (std::all_of(firsts.begin(), firsts.end(),
                        [&](int j) { return IsAncestor(sk, a, j); })) {
          claim(a, "wrist",
                info[static_cast<std::size_t>(a)].hand ? "hand name, above the fingers"
                                                       : "above the fingers");
          break;
        }
      }
    }
    if (std::none_of(chain.begin(), chain.end(), [](const auto& c) { return !c.empty(); }))
      out.problems.push_back(
          "no joint name says a finger (thumb, index, middle, ring, pinky); map them with "
          "\"joint_map\" in the rig JSON");
  }

  // Unique roles only.
  std::map<std::string, std::vector<int>> by_role;
  for (int j = 0; j < n; ++j)
    if (!claimed[static_cast<std::size_t>(j)].empty())
      by_role[claimed[static_cast<std::size_t>(j)]].push_back(j);
  for (const auto& [role, joints] : by_role) {
    if (joints.size() == 1) {
      out.role[static_cast<std::size_t>(joints[0])] = role;
      out.how[static_cast<std::size_t>(joints[0])] = how[static_cast<std::size_t>(joints[0])];
      continue;
    }
    std::string names;
    for (int j : joints)
      names += (names.empty() ? "'" : ", '") + sk.names[static_cast<std::size_t>(j)] + "'";
    out.problems.push_back("role " + role + " claimed by " + names + ": given to none");
  }
  for (std::string_view role : WebXrJointNames())
    if (!by_role.contains(std::string(role)) && !std::string_view(role).ends_with("-tip") &&
        !std::string_view(role).ends_with("finger-metacarpal"))
      out.problems.push_back("no joint plays " + std::string(role));
  return out;
}

}  // namespace handcast
