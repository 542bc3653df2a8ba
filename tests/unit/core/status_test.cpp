#include "core/status.h"

#include <gtest/gtest.h>

#include "core/file_io.h"

namespace handcast {
namespace {

StatusOr<int> Half(int x) {
  if (x % 2) return InvalidArgument("x: expected an even number, got " + std::to_string(x));
  return x / 2;
}

Status Quarter(int x, int* out) {
  HANDCAST_ASSIGN_OR_RETURN(int h, Half(x));
  HANDCAST_ASSIGN_OR_RETURN(*out, Half(h));
  return Status::Ok();
}

TEST(Status, CarriesCodeAndMessageThroughMacros) {
  int q = 0;
  EXPECT_TRUE(Quarter(8, &q).ok());
  EXPECT_EQ(q, 2);
  const Status s = Quarter(6, &q);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.ToString(), "invalid_argument: x: expected an even number, got 3");
  EXPECT_EQ(s.WithContext("pose.json").message(), "pose.json: x: expected an even number, got 3");
}

TEST(FileIo, ReadRefusesMissingDirectoriesAndOversizedFiles) {
  EXPECT_EQ(ReadFileToString("/nonexistent/x").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(ReadFileToString("/tmp").status().code(), StatusCode::kInvalidArgument);
  const std::string path = ::testing::TempDir() + "/io.txt";
  ASSERT_TRUE(WriteFileAtomically(path, "hello").ok());
  EXPECT_EQ(ReadFileToString(path).value(), "hello");
  EXPECT_EQ(ReadFileToString(path, 3).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace handcast
