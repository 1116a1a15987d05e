// Errors of the native engine.
//
// Every precondition of a kernel (sizes, finiteness, ordering, ranges) is checked before
// any computation and reported as an InvalidInput carrying the offending field's name;
// the Python seam (kinoreach.engine) turns it into kinoreach.errors.InvalidInputError
// with the same field. Nothing in the engine aborts or reads out of bounds on bad input.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace kinoreach {

/// A bad argument: the message starts with "<field>: " and names the value.
class InvalidInput : public std::invalid_argument {
 public:
  InvalidInput(std::string field, const std::string& what)
      : std::invalid_argument(field + ": " + what), field_(std::move(field)) {}
  const std::string& field() const noexcept { return field_; }

 private:
  std::string field_;
};

/// A computation that cannot finish (a trajectory that stalls at a singularity of the
/// path dynamics, or exceeds its step budget): kinoreach.errors.IntegrationError.
class IntegrationFailure : public std::runtime_error {
 public:
  explicit IntegrationFailure(const std::string& what) : std::runtime_error(what) {}
};

/// A trajectory whose step size underflowed (a stall at a singularity of the path
/// dynamics): an IntegrationFailure the seam reports as its own kind, since the reference
/// engine integrates frozen segments exactly and can pass where these steps stall.
class Stalled : public IntegrationFailure {
 public:
  explicit Stalled(const std::string& what) : IntegrationFailure(what) {}
};

/// Thrown by a caller's poll (a pending Ctrl-C) to abandon a long computation; the
/// Python error it stands for is already set.
class Interrupted : public std::exception {
 public:
  const char* what() const noexcept override { return "interrupted"; }
};

/// Formats a value for a message as Python's repr does: the shortest of 15, 16 or 17
/// significant digits that reads back as the same double.
inline std::string repr(double x) {
  std::string text;
  for (int digits = 15; digits <= 17; ++digits) {
    std::ostringstream out;
    out.precision(digits);
    out << x;
    text = out.str();
    if (digits == 17 || std::strtod(text.c_str(), nullptr) == x || x != x) break;
  }
  return text;
}

/// Throws InvalidInput(field, message) unless `ok`. A macro, so that the message (its
/// strings and number formatting, microseconds) is built only when the check fails:
/// checks run on every call and in loops over every input value.
#define KINOREACH_REQUIRE(ok, field, message)                         \
  do {                                                                \
    if (!(ok)) throw ::kinoreach::InvalidInput((field), (message));   \
  } while (false)

/// Throws unless every value of `x[0..n)` is finite: names the first one that is not.
void require_finite(const double* x, std::size_t n, const std::string& field);

}  // namespace kinoreach
