# gpis::solvers — training back ends behind one interface (solver.h).
file(GLOB GPIS_SOLVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(gpis_solvers ${GPIS_SOLVERS_SOURCES})
add_library(gpis::solvers ALIAS gpis_solvers)
set_target_properties(gpis_solvers PROPERTIES EXPORT_NAME solvers OUTPUT_NAME gpis_solvers)
target_include_directories(gpis_solvers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gpis_solvers PUBLIC Eigen3::Eigen PRIVATE OpenBLAS::OpenBLAS OpenMP::OpenMP_CXX Threads::Threads SuiteSparse::CHOLMOD)
# Eigen's own products on the calling thread: its OpenMP-parallel GEMM picks its blocking by the
# thread count, so results depended on OMP_NUM_THREADS (docs/reliability.md). The parallel work is
# ours (kernel loops) and OpenBLAS's, whose results do not depend on its thread count. PUBLIC, so
# that every target built against gpis (and find_package(gpis) users) instantiates Eigen alike.
target_compile_definitions(gpis_solvers PUBLIC EIGEN_DONT_PARALLELIZE)
gpis_configure_target(gpis_solvers)
install(TARGETS gpis_solvers EXPORT gpisTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(GPIS_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
