#include "weights/weight_cache.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>

#include "core/file_io.h"
#include "rig/builtin_finger.h"

namespace handcast {
namespace {

constexpr std::uint64_t kKey = 0x0123456789abcdefull;

// Three vertices: one fully on joint 2, one split 0.75 / 0.25, one over four joints.
SkinWeights SmallWeights() {
  SkinWeights w;
  w.joints = {2, 0, 0, 0, 1, 3, 0, 0, 4, 3, 2, 1};
  w.weights = {1.0f, 0, 0, 0, 0.75f, 0.25f, 0, 0, 0.4f, 0.3f, 0.2f, 0.1f};
  return w;
}

// A fresh folder under the system temp dir, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "handcast-weights-XXXXXX").string();
    path_ = mkdtemp(pattern.data());
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

TEST(WeightCache, EncodeDecodeRoundTripIsExact) {
  const SkinWeights w = SmallWeights();
  const std::string bytes = EncodeWeightCache(w, kKey);
  EXPECT_EQ(bytes.size(), 24u + 3 * 4 * 6 + 8);
  EXPECT_EQ(bytes.substr(0, 4), "HCWT");
  auto back = DecodeWeightCache(bytes, kKey, 3, 5);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->joints, w.joints);
  EXPECT_EQ(back->weights, w.weights);
}

TEST(WeightCache, RoundTripOfRealWeightsIsBitExact) {
  const Rig rig = MakeBuiltinFinger();
  auto w = ComputeBoneHeatWeights(rig.mesh, rig.skeleton);
  ASSERT_TRUE(w.ok());
  auto back = DecodeWeightCache(EncodeWeightCache(*w, kKey), kKey, rig.mesh.vertex_count(), 6);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->joints, w->joints);
  ASSERT_EQ(back->weights.size(), w->weights.size());
  EXPECT_EQ(std::memcmp(back->weights.data(), w->weights.data(), w->weights.size() * 4), 0);
}

TEST(WeightCache, RejectsEveryTruncation) {
  const std::string bytes = EncodeWeightCache(SmallWeights(), kKey);
  for (std::size_t len = 0; len < bytes.size(); ++len) {
    auto r = DecodeWeightCache(std::string_view(bytes).substr(0, len), kKey, 3, 5);
    EXPECT_FALSE(r.ok()) << "accepted " << len << " of " << bytes.size() << " bytes";
  }
  EXPECT_FALSE(DecodeWeightCache(bytes + '\0', kKey, 3, 5).ok()) << "accepted a trailing byte";
}

TEST(WeightCache, RejectsEveryFlippedBit) {
  const std::string bytes = EncodeWeightCache(SmallWeights(), kKey);
  for (std::size_t i = 0; i < bytes.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      std::string bad = bytes;
      bad[i] = static_cast<char>(bad[i] ^ (1 << bit));
      EXPECT_FALSE(DecodeWeightCache(bad, kKey, 3, 5).ok()) << "byte " << i << " bit " << bit;
    }
}

TEST(WeightCache, RejectsAnotherKeyOrShape) {
  const std::string bytes = EncodeWeightCache(SmallWeights(), kKey);
  auto wrong_key = DecodeWeightCache(bytes, kKey + 1, 3, 5);
  ASSERT_FALSE(wrong_key.ok());
  EXPECT_NE(wrong_key.status().message().find("key"), std::string::npos);
  EXPECT_FALSE(DecodeWeightCache(bytes, kKey, 4, 5).ok());  // another vertex count
  EXPECT_FALSE(DecodeWeightCache(bytes, kKey, 2, 5).ok());
  auto few_joints = DecodeWeightCache(bytes, kKey, 3, 4);  // joint 4 no longer exists
  ASSERT_FALSE(few_joints.ok());
  EXPECT_NE(few_joints.status().message().find("joint 4"), std::string::npos);
  EXPECT_FALSE(DecodeWeightCache(bytes, kKey, 3, 0).ok());
  EXPECT_FALSE(DecodeWeightCache("", kKey, 0, 5).ok());
  // A huge vertex count must not overflow the size computation into a match.
  EXPECT_FALSE(DecodeWeightCache(bytes, kKey, std::numeric_limits<std::size_t>::max(), 5).ok());
}

TEST(WeightCache, ChecksumIsNotTrustedForTheContent) {
  // Well-formed files (valid checksum) whose numbers are wrong.
  SkinWeights nan = SmallWeights();
  nan.weights[4] = std::nanf("");
  EXPECT_FALSE(DecodeWeightCache(EncodeWeightCache(nan, kKey), kKey, 3, 5).ok());
  SkinWeights negative = SmallWeights();
  negative.weights[4] = 1.25f;
  negative.weights[5] = -0.25f;
  EXPECT_FALSE(DecodeWeightCache(EncodeWeightCache(negative, kKey), kKey, 3, 5).ok());
  SkinWeights sum = SmallWeights();
  sum.weights[0] = 0.9f;
  auto bad_sum = DecodeWeightCache(EncodeWeightCache(sum, kKey), kKey, 3, 5);
  ASSERT_FALSE(bad_sum.ok());
  EXPECT_NE(bad_sum.status().message().find("sum"), std::string::npos);
  SkinWeights joint = SmallWeights();
  joint.joints[1] = 999;  // an unused slot still names a joint
  EXPECT_FALSE(DecodeWeightCache(EncodeWeightCache(joint, kKey), kKey, 3, 5).ok());
}

TEST(WeightCache, RandomContentWithValidChecksumIsRejectedOrValid) {
  // Random bit patterns (NaNs, denormals, huge joints) behind a correct header and checksum:
  // whatever Decode accepts must pass the same validation the skinning job applies.
  std::mt19937 rng(3);
  int accepted = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    SkinWeights w;
    const std::size_t n = 1 + rng() % 4;
    for (std::size_t i = 0; i < n * kMaxInfluences; ++i) {
      w.joints.push_back(static_cast<std::uint16_t>(trial % 2 ? rng() % 6 : rng()));
      const std::uint32_t bits = static_cast<std::uint32_t>(rng());
      // Half the trials use plausible weights (one slot of 1), the rest raw bits.
      w.weights.push_back(trial % 4 == 1 ? (i % kMaxInfluences == 0 ? 1.0f : 0.0f)
                                         : std::bit_cast<float>(bits));
    }
    auto r = DecodeWeightCache(EncodeWeightCache(w, kKey), kKey, n, 6);
    if (r.ok()) {
      ++accepted;
      EXPECT_TRUE(ValidateSkinWeights(*r, n, 6).ok()) << "trial " << trial;
    }
  }
  EXPECT_GT(accepted, 100);  // the plausible ones
}

TEST(WeightCache, KeyDependsOnMeshSkeletonAndOptions) {
  const Rig rig = MakeBuiltinFinger();
  const std::uint64_t base = WeightCacheKey(rig.mesh, rig.skeleton, {});
  EXPECT_EQ(base, WeightCacheKey(rig.mesh, rig.skeleton, {}));

  TriangleMesh moved = rig.mesh;
  moved.positions_m[100].x = std::nextafter(moved.positions_m[100].x, 1.0f);
  EXPECT_NE(base, WeightCacheKey(moved, rig.skeleton, {}));
  TriangleMesh rewound = rig.mesh;
  std::swap(rewound.indices[0], rewound.indices[1]);
  EXPECT_NE(base, WeightCacheKey(rewound, rig.skeleton, {}));

  Skeleton renamed = rig.skeleton;
  renamed.names[3] = "index-finger-phalanx-middle";
  EXPECT_NE(base, WeightCacheKey(rig.mesh, renamed, {}));
  Skeleton shifted = rig.skeleton;
  shifted.bind_world[4][3].z += 0.001f;
  EXPECT_NE(base, WeightCacheKey(rig.mesh, shifted, {}));

  BoneHeatOptions c;
  c.heat_c = 2.0;
  EXPECT_NE(base, WeightCacheKey(rig.mesh, rig.skeleton, c));
  BoneHeatOptions min_weight;
  min_weight.min_weight = 0.02f;
  EXPECT_NE(base, WeightCacheKey(rig.mesh, rig.skeleton, min_weight));
  BoneHeatOptions blind;
  blind.visibility = false;
  EXPECT_NE(base, WeightCacheKey(rig.mesh, rig.skeleton, blind));
}

TEST(WeightCache, DefaultDirFollowsTheEnvironment) {
  const char* saved[3] = {std::getenv("HANDCAST_CACHE_DIR"), std::getenv("XDG_CACHE_HOME"),
                          std::getenv("HOME")};
  const std::string keep[3] = {saved[0] ? saved[0] : "", saved[1] ? saved[1] : "",
                               saved[2] ? saved[2] : ""};
  setenv("HANDCAST_CACHE_DIR", "/tmp/hc", 1);
  setenv("XDG_CACHE_HOME", "/tmp/xdg", 1);
  setenv("HOME", "/home/someone", 1);
  EXPECT_EQ(DefaultWeightCacheDir(), "/tmp/hc");
  unsetenv("HANDCAST_CACHE_DIR");
  EXPECT_EQ(DefaultWeightCacheDir(), "/tmp/xdg/handcast");
  setenv("XDG_CACHE_HOME", "relative/ignored", 1);
  EXPECT_EQ(DefaultWeightCacheDir(), "/home/someone/.cache/handcast");
  unsetenv("XDG_CACHE_HOME");
  EXPECT_EQ(DefaultWeightCacheDir(), "/home/someone/.cache/handcast");
  unsetenv("HOME");
  EXPECT_EQ(DefaultWeightCacheDir(), "");
  const char* names[3] = {"HANDCAST_CACHE_DIR", "XDG_CACHE_HOME", "HOME"};
  for (int i = 0; i < 3; ++i) {
    if (saved[i])
      setenv(names[i], keep[i].c_str(), 1);
    else
      unsetenv(names[i]);
  }
}

TEST(WeightCache, SecondLoadComesFromTheCacheWithIdenticalWeights) {
  TempDir tmp;
  const std::string dir = tmp.path() + "/nested/cache";  // created on the first write
  const Rig rig = MakeBuiltinFinger();
  bool from_cache = true;
  auto first = LoadOrComputeBoneHeatWeights(rig.mesh, rig.skeleton, {}, dir, {}, &from_cache);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_FALSE(from_cache);
  std::size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().filename().string().rfind("weights-", 0), 0u);
    EXPECT_EQ(entry.path().extension(), ".bin");
    ++files;
  }
  EXPECT_EQ(files, 1u);

  bool progress_called = false;
  auto second = LoadOrComputeBoneHeatWeights(
      rig.mesh, rig.skeleton, {}, dir, [&](std::string_view, double) { progress_called = true; },
      &from_cache);
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  EXPECT_TRUE(from_cache);
  EXPECT_FALSE(progress_called);
  EXPECT_EQ(second->joints, first->joints);
  EXPECT_EQ(second->weights, first->weights);

  // Other options: another file, computed.
  BoneHeatOptions other;
  other.heat_c = 2.0;
  ASSERT_TRUE(
      LoadOrComputeBoneHeatWeights(rig.mesh, rig.skeleton, other, dir, {}, &from_cache).ok());
  EXPECT_FALSE(from_cache);
}

TEST(WeightCache, CorruptFileIsRecomputedAndRewritten) {
  TempDir tmp;
  const Rig rig = MakeBuiltinFinger();
  const std::uint64_t key = WeightCacheKey(rig.mesh, rig.skeleton, {});
  char name[64];
  std::snprintf(name, sizeof(name), "/weights-%016llx.bin", static_cast<unsigned long long>(key));
  const std::string path = tmp.path() + name;
  ASSERT_TRUE(WriteFileAtomically(path, "HCWT but not really").ok());
  bool from_cache = true;
  auto w = LoadOrComputeBoneHeatWeights(rig.mesh, rig.skeleton, {}, tmp.path(), {}, &from_cache);
  ASSERT_TRUE(w.ok());
  EXPECT_FALSE(from_cache);
  auto bytes = ReadFileToString(path);
  ASSERT_TRUE(bytes.ok());
  auto decoded = DecodeWeightCache(*bytes, key, rig.mesh.vertex_count(), 6);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_EQ(decoded->weights, w->weights);
}

TEST(WeightCache, UnwritableFolderIsNotAnError) {
  TempDir tmp;
  const std::string file = tmp.path() + "/a-file";
  ASSERT_TRUE(WriteFileAtomically(file, "x").ok());
  const Rig rig = MakeBuiltinFinger();
  bool from_cache = true;
  // The "folder" is below a regular file: it can be neither created nor written.
  auto w =
      LoadOrComputeBoneHeatWeights(rig.mesh, rig.skeleton, {}, file + "/cache", {}, &from_cache);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  EXPECT_FALSE(from_cache);
  EXPECT_TRUE(ValidateSkinWeights(*w, rig.mesh.vertex_count(), 6).ok());
}

TEST(WeightCache, EmptyFolderMeansNoCaching) {
  const Rig rig = MakeBuiltinFinger();
  bool from_cache = true;
  ASSERT_TRUE(LoadOrComputeBoneHeatWeights(rig.mesh, rig.skeleton, {}, "", {}, &from_cache).ok());
  EXPECT_FALSE(from_cache);
}

}  // namespace
}  // namespace handcast
