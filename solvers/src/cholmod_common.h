#pragma once
// What the CHOLMOD users of gpis_solvers share (private): status names for messages, and a
// cholmod_common of one's own. CHOLMOD's common holds a status and counters that each call
// writes, so callers on several threads (a grasp's lines, the ranking's workers, column blocks
// of shared shapes) each get their own; the factor itself is only read by solves.
#include <cholmod.h>

namespace gpis::solvers::detail {

inline const char* cholmod_status_name(int status) {
  switch (status) {
    case CHOLMOD_OK: return "CHOLMOD_OK";
    case CHOLMOD_NOT_INSTALLED: return "CHOLMOD_NOT_INSTALLED";
    case CHOLMOD_OUT_OF_MEMORY: return "CHOLMOD_OUT_OF_MEMORY";
    case CHOLMOD_TOO_LARGE: return "CHOLMOD_TOO_LARGE";
    case CHOLMOD_INVALID: return "CHOLMOD_INVALID";
    case CHOLMOD_GPU_PROBLEM: return "CHOLMOD_GPU_PROBLEM";
    case CHOLMOD_NOT_POSDEF: return "CHOLMOD_NOT_POSDEF";
    case CHOLMOD_DSMALL: return "CHOLMOD_DSMALL";
  }
  return "unknown CHOLMOD status";
}

// A started cholmod_common (long indices) that prints nothing, finished on destruction.
struct OwnCholmodCommon {
  cholmod_common c{};
  OwnCholmodCommon() {
    cholmod_l_start(&c);
    c.print = 0;
    c.error_handler = nullptr;
  }
  ~OwnCholmodCommon() { cholmod_l_finish(&c); }
  OwnCholmodCommon(const OwnCholmodCommon&) = delete;
  OwnCholmodCommon& operator=(const OwnCholmodCommon&) = delete;
};

}  // namespace gpis::solvers::detail
