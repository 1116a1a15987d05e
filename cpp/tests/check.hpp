// What the engine's C++ unit tests share: a check that counts failures instead of
// stopping (each test executable returns non-zero when any failed; ctest runs them),
// and the test that a call raises InvalidInput naming a field.
#pragma once

#include <cstdio>
#include <functional>
#include <string>

#include "kinoreach/errors.hpp"

namespace kinoreach_test {

inline int failures = 0;

inline void check(bool ok, const std::string& what, int line) {
  if (!ok) {
    ++failures;
    std::fprintf(stderr, "FAIL line %d: %s\n", line, what.c_str());
  }
}

/// Whether `f` throws InvalidInput naming `field` (its message starting "field: ").
inline bool raises(const std::function<void()>& f, const std::string& field) {
  try {
    f();
  } catch (const kinoreach::InvalidInput& e) {
    return e.field() == field && std::string(e.what()).rfind(field + ": ", 0) == 0;
  }
  return false;
}

}  // namespace kinoreach_test

#define CHECK(cond) ::kinoreach_test::check((cond), #cond, __LINE__)
