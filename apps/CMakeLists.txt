# The `gpis` command-line tool: one binary with subcommands (apps/gpis/*.cpp).
file(GLOB GPIS_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gpis/*.cpp)
if(NOT GPIS_APP_SOURCES)
  return()
endif()
find_package(CLI11 CONFIG REQUIRED)
add_executable(gpis ${GPIS_APP_SOURCES})
target_link_libraries(gpis PRIVATE gpis_gp CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
if(TARGET gpis_inputs)
  target_link_libraries(gpis PRIVATE gpis_inputs)
  target_compile_definitions(gpis PRIVATE GPIS_HAVE_INPUTS=1)
endif()
if(TARGET gpis_grasp)
  target_link_libraries(gpis PRIVATE gpis_grasp)
  target_compile_definitions(gpis PRIVATE GPIS_HAVE_GRASP=1)
endif()
target_link_libraries(gpis PRIVATE gpis_pipeline)
# `mpirun -np K gpis batch` (apps/gpis/batch_mpi.cpp) when MPI is found; without it, batch runs on threads.
if(GPIS_MPI)
  if(MPI_C_FOUND)
    target_link_libraries(gpis PRIVATE MPI::MPI_C)
    # The C API only: no deprecated C++ bindings (libmpi_cxx).
    target_compile_definitions(gpis PRIVATE GPIS_HAVE_MPI=1 OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)
  else()
    message(STATUS "gpis batch: no MPI found (libopenmpi-dev), building the threads-only batch")
  endif()
endif()
# Compiled 4 files a translation unit (CMake's unity build): the commands share CLI11, Eigen and
# nlohmann/json, which one unit then compiles once (docs/benchmarks.md, issue 19). The files'
# private helpers must have distinct names (shared ones: command.h, grasp_common.h, solver_flags.h).
set_target_properties(gpis PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE 4)
gpis_configure_target(gpis)
install(TARGETS gpis EXPORT gpisTargets)
