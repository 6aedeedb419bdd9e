#pragma once
// The error hierarchy of talkbench and the check macros that throw it.
//
// Every precondition on user data throws a type rooted at tb::Error. Only
// `main` catches it, prints the one-line message and returns 1 (2 for a
// UsageError). Messages name the thing at fault (a file, an option, a shape)
// and carry both the expected and the actual value.
//
// The source place of a check (file:line) is kept apart from the message, in
// place(): a user reads what is wrong with their input, not where in
// talkbench it was found. `main` prints the place for an InternalError (a
// talkbench bug) always, and for every error when TB_DEBUG is set.
//
// Example:
//   TB_CHECK_EQ(pred.vertices(), gt.vertices(), ShapeError, "vertex count");
//   // throws ShapeError: what() "vertex count: expected 5023, got 5022",
//   // place() "metrics/ver.cpp:41"

#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace tb {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  // "file.cpp:41" for errors thrown by the check macros; "" otherwise.
  const std::string& place() const { return place_; }
  void set_place(std::string place) { place_ = std::move(place); }

 private:
  std::string place_;
};

// Array shapes, index ranges, lengths that disagree.
class ShapeError : public Error {
 public:
  using Error::Error;
};

// A file that is not what its reader expects. Build with format_error() so the
// message names the file and the byte offset or line.
class FormatError : public Error {
 public:
  using Error::Error;
};

// A dataset folder that is missing a part, or whose parts disagree.
class DatasetError : public Error {
 public:
  using Error::Error;
};

// A bad option value or configuration file.
class ConfigError : public Error {
 public:
  using Error::Error;
};

// The reference model: checkpoints, weights, devices.
class ModelError : public Error {
 public:
  using Error::Error;
};

// The operating system refused: a file that cannot be opened, written, renamed.
class IoError : public Error {
 public:
  using Error::Error;
};

// A broken invariant of talkbench itself (a bug, never bad input); `main`
// prints it with its source place.
class InternalError : public Error {
 public:
  using Error::Error;
};

// Bad command-line usage; `main` exits 2 on it.
class UsageError : public Error {
 public:
  using Error::Error;
};

// "FILE: WHERE: WHAT", e.g. "a.npy: byte 10: expected the magic \x93NUMPY".
// `where` may be empty ("FILE: WHAT").
FormatError format_error(const std::string& file, const std::string& where, const std::string& what);

namespace detail {
// `error` with place() set to "file:line".
template <typename E>
E placed(E error, const char* file, int line) {
  error.set_place(fmt::format("{}:{}", file, line));
  return error;
}
}  // namespace detail

}  // namespace tb

// TB_CHECK(cond, ErrorType, "format {}", args...): throws ErrorType with the
// formatted message (and the source place in place()) when cond is false.
#define TB_CHECK(cond, ErrorType, ...)                                                        \
  do {                                                                                        \
    if (!(cond)) {                                                                            \
      throw ::tb::detail::placed(ErrorType(fmt::format(__VA_ARGS__)), __FILE__, __LINE__);    \
    }                                                                                         \
  } while (0)

// TB_CHECK_EQ(a, b, ErrorType, "what"): "what: expected <b>, got <a>".
#define TB_CHECK_EQ(actual, expected, ErrorType, what)                                   \
  do {                                                                                   \
    const auto& tb_actual_ = (actual);                                                   \
    const auto& tb_expected_ = (expected);                                               \
    if (!(tb_actual_ == tb_expected_)) {                                                 \
      throw ::tb::detail::placed(                                                        \
          ErrorType(fmt::format("{}: expected {}, got {}", what, tb_expected_, tb_actual_)), \
          __FILE__, __LINE__);                                                           \
    }                                                                                    \
  } while (0)

// TB_CHECK_RANGE(v, lo, hi, ErrorType, "what"): lo <= v < hi.
#define TB_CHECK_RANGE(value, lo, hi, ErrorType, what)                                   \
  do {                                                                                   \
    const auto& tb_value_ = (value);                                                     \
    if (!(tb_value_ >= (lo) && tb_value_ < (hi))) {                                      \
      throw ::tb::detail::placed(                                                        \
          ErrorType(fmt::format("{}: {} is outside [{}, {})", what, tb_value_, (lo), (hi))), \
          __FILE__, __LINE__);                                                           \
    }                                                                                    \
  } while (0)
