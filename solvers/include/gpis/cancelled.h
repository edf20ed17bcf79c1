#pragma once
// Thrown by a long call whose caller asked it to stop through a `cancelled` hook (the
// optimiser's and the ranking's options; the Python module sets them on Ctrl-C). Not a
// gpis::Error: nothing was wrong with the request.
#include <stdexcept>
#include <string>

namespace gpis {

class Cancelled : public std::runtime_error {
 public:
  explicit Cancelled(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace gpis
