# gpis::gp — kernels, the GP model, likelihood and hyperparameter optimisation, model I/O.
file(GLOB GPIS_GP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(gpis_gp ${GPIS_GP_SOURCES})
add_library(gpis::gp ALIAS gpis_gp)
set_target_properties(gpis_gp PROPERTIES EXPORT_NAME gp OUTPUT_NAME gpis_gp)
target_include_directories(gpis_gp PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gpis_gp PUBLIC gpis_solvers Eigen3::Eigen
  PRIVATE NLopt::nlopt nlohmann_json::nlohmann_json OpenBLAS::OpenBLAS OpenMP::OpenMP_CXX Threads::Threads)
gpis_configure_target(gpis_gp)
gpis_fuzzed_sources(PARSERS src/csv_reader.cpp src/model_io.cpp src/read_file.cpp src/training_data.cpp)
install(TARGETS gpis_gp EXPORT gpisTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(GPIS_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
