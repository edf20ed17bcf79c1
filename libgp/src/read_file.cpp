#include "gpis/gp/read_file.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "gpis/error.h"

namespace gpis::gp {

std::string read_file(const std::string& path, const std::string& what) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    throw input_error(located(path, 0, "cannot open the " + what + ": is a directory (expected a readable " + what + ")"));
  errno = 0;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const std::string reason = errno != 0 ? std::strerror(errno) : "not readable";
    throw input_error(located(path, 0, "cannot open the " + what + ": " + reason + " (expected a readable " + what + ")"));
  }
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (in.bad()) throw input_error(located(path, 0, "read error in the " + what + " (expected a readable " + what + ")"));
  return bytes.str();
}

}  // namespace gpis::gp
