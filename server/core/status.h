// Errors a user can cause (bad file, bad field, bad value) travel as Status / StatusOr<T>,
// after Draco's Status/StatusOr. Invariants the program itself guarantees are asserted instead.
// A message names what was wrong: which file, which field, what was expected.
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace handcast {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,  // a value or field that is wrong (NaN, out of range, unknown name)
  kNotFound,         // a file, joint or stream that does not exist
  kParseError,       // bytes that are not the format they claim to be
  kUnsupported,      // well-formed input the program cannot handle (scaled joints under DQS)
  kIoError,          // the operating system refused (read, write, permissions)
  kInternal,
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}
  static Status Ok() { return {}; }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "invalid_argument: pose.json: angles.index-finger-tip[0]: expected a finite number".
  std::string ToString() const;

  // Prefixes context ("rig.json: ") to the message; keeps the code.
  Status WithContext(const std::string& context) const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status InvalidArgument(std::string m) {
  return {StatusCode::kInvalidArgument, std::move(m)};
}
inline Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
inline Status ParseError(std::string m) { return {StatusCode::kParseError, std::move(m)}; }
inline Status Unsupported(std::string m) { return {StatusCode::kUnsupported, std::move(m)}; }
inline Status IoError(std::string m) { return {StatusCode::kIoError, std::move(m)}; }
inline Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }

template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(Status status) : status_(std::move(status)) { assert(!status_.ok()); }  // NOLINT
  StatusOr(T value) : value_(std::move(value)) {}                                  // NOLINT

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  T& value() & {
    assert(ok());
    return *value_;
  }
  const T& value() const& {
    assert(ok());
    return *value_;
  }
  T&& value() && {
    assert(ok());
    return std::move(*value_);
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace handcast

#define HANDCAST_CONCAT_INNER(a, b) a##b
#define HANDCAST_CONCAT(a, b) HANDCAST_CONCAT_INNER(a, b)

// Returns the Status from the enclosing function when `expr` is not ok.
#define HANDCAST_RETURN_IF_ERROR(expr)                   \
  do {                                                   \
    ::handcast::Status handcast_status_ = (expr);        \
    if (!handcast_status_.ok()) return handcast_status_; \
  } while (false)

// `HANDCAST_ASSIGN_OR_RETURN(auto x, MakeX());` moves the value into x or returns the error.
#define HANDCAST_ASSIGN_OR_RETURN(lhs, expr) \
  HANDCAST_ASSIGN_OR_RETURN_IMPL(HANDCAST_CONCAT(handcast_statusor_, __LINE__), lhs, expr)
#define HANDCAST_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                                   \
  if (!tmp.ok()) return tmp.status();                  \
  lhs = std::move(tmp).value()
