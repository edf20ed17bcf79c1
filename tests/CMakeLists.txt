# Catch2 v2 tests: one executable per component folder, one file per unit.
# Tests tagged [slow] get the ctest label "slow" and are left out of the default
# run (scripts/test.sh runs `ctest -LE slow`); `ctest -L slow` runs them.
find_package(Catch2 2 REQUIRED)
include(Catch)

add_library(gpis_catch_main OBJECT catch_main.cpp)
target_link_libraries(gpis_catch_main PUBLIC Catch2::Catch2)
target_compile_definitions(gpis_catch_main PUBLIC GPIS_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
                                                 GPIS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

function(gpis_add_test_folder folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/test_*.cpp)
  if(NOT sources)
    return()
  endif()
  set(exe gpis_tests_${folder})
  add_executable(${exe} ${sources} $<TARGET_OBJECTS:gpis_catch_main>)
  target_link_libraries(${exe} PRIVATE gpis_catch_main ${ARGN})
  target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gpis_configure_target(${exe})
  catch_discover_tests(${exe} TEST_SPEC "~[slow]" TEST_PREFIX "${folder}: " PROPERTIES TIMEOUT 900)
  catch_discover_tests(${exe} TEST_SPEC "[slow]" TEST_PREFIX "${folder} (slow): " PROPERTIES LABELS slow TIMEOUT 3600)
endfunction()

gpis_add_test_folder(solvers gpis_solvers)
gpis_add_test_folder(gp gpis_gp)
if(TARGET gpis_grasp)
  gpis_add_test_folder(grasp gpis_grasp)
endif()
if(TARGET gpis)
  file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_*.cpp)
  gpis_add_test_folder(cli gpis_gp)
  if(TARGET gpis_tests_cli)
    add_dependencies(gpis_tests_cli gpis)
    target_compile_definitions(gpis_tests_cli PRIVATE GPIS_EXE="$<TARGET_FILE:gpis>")
  endif()
endif()
