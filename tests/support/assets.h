// Tests that need something outside the repository: the npm assets (the WebXR hand under
// node_modules/@webxr-input-profiles, the leapjs-plugins recording), Debian tools (nats-server,
// draco_decoder, Blender), files another test writes. scripts/setup.sh installs all of them.
//
//   HANDCAST_REQUIRE_ASSET(present, what)
//     present: a condition, or a path (std::string, const char*, std::filesystem::path) that
//     must exist; what: the message, streamed (`path << " is missing"`).
//     Absent: the test is skipped, or, with HANDCAST_REQUIRE_ASSETS=1 in the environment (as
//     scripts/test.sh sets it), fails, so a broken set-up cannot pass as a green run.
//     A fatal failure: in SetUp() it keeps the test body from running, as a skip does.
//
//   HANDCAST_OPTIONAL_SHARED_DATA(present, what)
//     For data that only some machines have (the extra Leap recordings in
//     ../shared/data/leap-recordings, HANDCAST_SHARED_DATA_DIR): absent, the test is skipped,
//     whatever HANDCAST_REQUIRE_ASSETS says.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string_view>
#include <type_traits>

namespace handcast::testing {

// HANDCAST_REQUIRE_ASSETS=1: a missing asset fails the test instead of skipping it.
inline bool AssetsRequired() {
  const char* v = std::getenv("HANDCAST_REQUIRE_ASSETS");
  return v != nullptr && std::strcmp(v, "1") == 0;
}

// A path exists; anything else is tested for truth (a bool, a pointer, a std::optional).
template <typename T>
bool AssetPresent(const T& present) {
  if constexpr (std::is_convertible_v<const T&, std::string_view>) {
    return std::filesystem::exists(std::string_view(present));
  } else if constexpr (std::is_same_v<T, std::filesystem::path>) {
    return std::filesystem::exists(present);
  } else {
    return static_cast<bool>(present);
  }
}

}  // namespace handcast::testing

#define HANDCAST_REQUIRE_ASSET(present, what)                           \
  switch (0)                                                            \
  case 0:                                                               \
  default:                                                              \
    if (::handcast::testing::AssetPresent(present)) {                   \
    } else if (::handcast::testing::AssetsRequired())                   \
      GTEST_FAIL() << "required (HANDCAST_REQUIRE_ASSETS=1): " << what; \
    else                                                                \
      GTEST_SKIP() << what

#define HANDCAST_OPTIONAL_SHARED_DATA(present, what)  \
  switch (0)                                          \
  case 0:                                             \
  default:                                            \
    if (::handcast::testing::AssetPresent(present)) { \
    } else                                            \
      GTEST_SKIP() << what
