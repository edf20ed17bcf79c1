# Build speed (issue 19; measured in docs/benchmarks.md, "CI time"): compile through ccache when
# it is installed (Debian's ccache; nothing is installed for it). Precompiled headers were
# measured and left out: at the sanitizer build's -O1 a test file took 8.06 s with Catch2, Eigen
# and nlohmann/json precompiled against 7.79 s without, because parsing is a small part of it.
option(GPIS_CCACHE "Compile through ccache when it is installed" ON)
if(GPIS_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(GPIS_CCACHE_PROGRAM ccache)
  if(GPIS_CCACHE_PROGRAM)
    set(CMAKE_CXX_COMPILER_LAUNCHER ${GPIS_CCACHE_PROGRAM})
    set(CMAKE_C_COMPILER_LAUNCHER ${GPIS_CCACHE_PROGRAM})
  endif()
endif()
