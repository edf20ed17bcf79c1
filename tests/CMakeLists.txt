# Catch2 v2 tests: one executable per component folder, one file per unit.
# Tests tagged [slow] get the ctest label "slow" and are left out of the default
# run (scripts/test.sh runs `ctest -LE slow`); `ctest -L slow` runs them.
find_package(Catch2 2 REQUIRED)
include(Catch)

add_library(gpis_catch_main OBJECT catch_main.cpp)
target_link_libraries(gpis_catch_main PUBLIC Catch2::Catch2)
target_compile_definitions(gpis_catch_main PUBLIC GPIS_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
                                                 GPIS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# A folder's test files are compiled GPIS_TEST_UNITY_BATCH at a time as one translation unit
# (CMake's unity build): they instantiate the same Eigen and Catch2 templates, which one unit
# then compiles once; 0 compiles them one by one (docs/benchmarks.md, issue 19). Their
# file-scope helpers must therefore have distinct names within a folder (the shared ones are in
# cli/cli_runner.h, expect_error.h and the folders' fixture headers).
set(GPIS_TEST_UNITY_BATCH 4 CACHE STRING "Test files per translation unit (0: no unity build)")

function(gpis_add_test_folder folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/test_*.cpp)
  if(NOT sources)
    return()
  endif()
  set(exe gpis_tests_${folder})
  add_executable(${exe} ${sources} $<TARGET_OBJECTS:gpis_catch_main>)
  target_link_libraries(${exe} PRIVATE gpis_catch_main ${ARGN})
  target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  if(GPIS_TEST_UNITY_BATCH GREATER 0)
    set_target_properties(${exe} PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH
                                            UNITY_BUILD_BATCH_SIZE ${GPIS_TEST_UNITY_BATCH})
  endif()
  gpis_configure_target(${exe})
  # --warn NoTests: a ctest entry that matches no test case fails instead of passing with "No
  # tests ran" (a name with ';' is split into two such entries by catch_discover_tests; nine test
  # cases went unrun that way until session 10).
  catch_discover_tests(${exe} TEST_SPEC "~[slow]~[heavy]" TEST_PREFIX "${folder}: " EXTRA_ARGS --warn NoTests
                       PROPERTIES TIMEOUT 900)
  # [heavy]: in the default run, but left out under the sanitizers (scripts/sanitize.sh): numeric
  # property tests whose sanitized run costs 27-79 s each while lighter tests cover the same code.
  catch_discover_tests(${exe} TEST_SPEC "[heavy]~[slow]" TEST_PREFIX "${folder}: " EXTRA_ARGS --warn NoTests
                       PROPERTIES LABELS heavy TIMEOUT 900)
  catch_discover_tests(${exe} TEST_SPEC "[slow]" TEST_PREFIX "${folder} (slow): " EXTRA_ARGS --warn NoTests
                       PROPERTIES LABELS slow TIMEOUT 3600)
endfunction()

gpis_add_test_folder(solvers gpis_solvers)
gpis_add_test_folder(gp gpis_gp OpenMP::OpenMP_CXX)
if(TARGET gpis_inputs)
  gpis_add_test_folder(inputs gpis_inputs)
endif()
if(TARGET gpis_grasp)
  gpis_add_test_folder(grasp gpis_grasp)
endif()
if(TARGET gpis_pipeline)
  gpis_add_test_folder(pipeline gpis_pipeline OpenMP::OpenMP_CXX)
endif()
if(TARGET gpis)
  gpis_add_test_folder(cli gpis_pipeline)
  if(TARGET gpis_tests_cli)
    add_dependencies(gpis_tests_cli gpis)
    target_compile_definitions(gpis_tests_cli PRIVATE GPIS_EXE="$<TARGET_FILE:gpis>")
    # `gpis batch` under mpirun (tests/cli/test_cli_batch.cpp), when the app was built with MPI.
    if(MPI_C_FOUND AND MPIEXEC_EXECUTABLE)
      target_compile_definitions(gpis_tests_cli PRIVATE GPIS_MPIEXEC="${MPIEXEC_EXECUTABLE}")
    endif()
  endif()
endif()
