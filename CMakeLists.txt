cmake_minimum_required(VERSION 3.22)
project(gpis VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Gaussian Process Implicit Surfaces and grasp quality under shape uncertainty")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

option(GPIS_BUILD_TESTS "Build the Catch2 tests" ON)
option(GPIS_BUILD_BENCHMARKS "Build the benchmark apps" ON)
option(GPIS_NATIVE "Compile for this machine's CPU (-march=native)" OFF)
option(GPIS_WERROR "Treat warnings in the project's own code as errors" OFF)
option(GPIS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GPIS_MPI "Build `gpis batch` with MPI when an MPI library is found" ON)
option(GPIS_REQUIRE_MPI "Fail the configuration when MPI is not found (CI)" OFF)
option(GPIS_PYTHON "Build the Python module (python/) when pybind11 and Python 3 are found" ON)
option(GPIS_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only; scripts/fuzz.sh)" OFF)
if(GPIS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "GPIS_FUZZ needs clang (CXX=clang++-14; scripts/setup.sh --fuzz)")
  endif()
  # Sanitizers for everything the fuzzers link; libFuzzer's coverage instrumentation only where the
  # fuzzers aim (gpis_fuzzed_sources in each library): the same build runs the whole test suite
  # (scripts/sanitizer_build.sh), and with coverage on every file its numerical tests ran 2.5x
  # slower (docs/benchmarks.md, issue 19).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
include(gpisWarnings)
include(gpisBuildSpeed)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenBLAS REQUIRED)          # BLAS and LAPACK (dpotrf) for the dense back end
find_package(NLopt REQUIRED)             # multi-start hyperparameter optimisation
find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED)           # threaded kernel assembly
find_package(nlohmann_json 3 REQUIRED)   # model files and JSON reports
find_package(CHOLMOD)                    # sparse back end (cmake/FindCHOLMOD.cmake)
find_package(Qhull CONFIG REQUIRED)      # convex hulls for Ferrari-Canny (libqhull_r)
if(GPIS_MPI)
  find_package(MPI COMPONENTS C)         # `mpirun -np K gpis batch` (OpenMPI); optional
  if(GPIS_REQUIRE_MPI AND NOT MPI_C_FOUND)
    message(FATAL_ERROR "GPIS_REQUIRE_MPI: no MPI found (scripts/setup.sh installs libopenmpi-dev)")
  endif()
endif()

add_subdirectory(solvers)
add_subdirectory(libgp)
add_subdirectory(libinputs)
add_subdirectory(libgrasp)
add_subdirectory(libpipeline)
add_subdirectory(apps)

# The Python module (python/, docs/python.md): Debian's interpreter unless one is given, since
# it is the one with numpy (python3-numpy). Not in sanitizer or fuzzing builds: an ASan
# extension module cannot be loaded by an interpreter that was not built with ASan.
if(GPIS_PYTHON AND NOT GPIS_SANITIZE AND NOT GPIS_FUZZ)
  if(NOT Python_EXECUTABLE AND PYTHON_EXECUTABLE)  # the older spelling, as pybind11's docs use it
    set(Python_EXECUTABLE ${PYTHON_EXECUTABLE})
  endif()
  if(NOT Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python 3 COMPONENTS Interpreter Development.Module)
  if(Python_FOUND)
    find_package(pybind11 CONFIG)
  endif()
  if(Python_FOUND AND pybind11_FOUND)
    add_subdirectory(python)
  else()
    message(STATUS "gpis Python module: skipped (needs pybind11-dev and python3-dev; scripts/setup.sh)")
  endif()
endif()

if(GPIS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GPIS_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# ---- install and export: find_package(gpis) gives gpis::gp, gpis::solvers, gpis::grasp
include(CMakePackageConfigHelpers)
install(EXPORT gpisTargets NAMESPACE gpis:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gpis)
configure_package_config_file(cmake/gpisConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/gpisConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gpis)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/gpisConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES cmake/FindOpenBLAS.cmake cmake/FindCHOLMOD.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/gpisConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/gpisConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gpis)
