# gpis::solvers — training back ends behind one interface (solver.h).
file(GLOB GPIS_SOLVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(gpis_solvers ${GPIS_SOLVERS_SOURCES})
add_library(gpis::solvers ALIAS gpis_solvers)
set_target_properties(gpis_solvers PROPERTIES EXPORT_NAME solvers OUTPUT_NAME gpis_solvers)
target_include_directories(gpis_solvers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gpis_solvers PUBLIC Eigen3::Eigen PRIVATE OpenBLAS::OpenBLAS OpenMP::OpenMP_CXX Threads::Threads SuiteSparse::CHOLMOD)
gpis_configure_target(gpis_solvers)
install(TARGETS gpis_solvers EXPORT gpisTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(GPIS_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
