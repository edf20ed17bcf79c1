# gpis::grasp — grasp parameters along lines of action and grasp quality.
file(GLOB GPIS_GRASP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT GPIS_GRASP_SOURCES)
  return()  # nothing to build yet
endif()
add_library(gpis_grasp ${GPIS_GRASP_SOURCES})
add_library(gpis::grasp ALIAS gpis_grasp)
set_target_properties(gpis_grasp PROPERTIES EXPORT_NAME grasp OUTPUT_NAME gpis_grasp)
target_include_directories(gpis_grasp PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gpis_grasp PUBLIC gpis_gp Eigen3::Eigen PRIVATE Threads::Threads)
target_link_libraries(gpis_grasp PRIVATE Qhull::qhull_r OpenBLAS::OpenBLAS)
gpis_configure_target(gpis_grasp)
# (ferrari_canny.cpp is left out: with edge counters the exact-quality tests, which run its
# support functions millions of times, took 1.3-1.9x as long under the sanitizers.)
gpis_fuzzed_sources(PARSERS src/grasp_file.cpp
                    NUMERIC src/expanding_polytope.cpp src/expanding_polytope_3.cpp
                            src/expanding_polytope_4.cpp src/expanding_polytope_5.cpp src/expanding_polytope_6.cpp)
install(TARGETS gpis_grasp EXPORT gpisTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(GPIS_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
