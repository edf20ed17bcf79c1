#pragma once
// The gpis::Error a call throws, for tests that then check its category and message; a test
// failure when it throws none.
#include <catch2/catch.hpp>

#include "gpis/error.h"

namespace gpis::test {

template <class F>
gpis::Error error_of(F&& f) {
  try {
    f();
  } catch (const gpis::Error& e) {
    return e;
  }
  FAIL("no gpis::Error was thrown");
  return gpis::Error(gpis::ErrorCategory::Usage, "");
}

}  // namespace gpis::test
