# gpis::inputs — GPIS training sets from TSDF grids, point clouds, meshes,
# simulated depth views, and the bundled objects.
file(GLOB GPIS_INPUTS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT GPIS_INPUTS_SOURCES)
  return()
endif()
add_library(gpis_inputs ${GPIS_INPUTS_SOURCES})
add_library(gpis::inputs ALIAS gpis_inputs)
set_target_properties(gpis_inputs PROPERTIES EXPORT_NAME inputs OUTPUT_NAME gpis_inputs)
target_include_directories(gpis_inputs PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gpis_inputs PUBLIC gpis_gp Eigen3::Eigen PRIVATE Threads::Threads)
gpis_configure_target(gpis_inputs)
gpis_fuzzed_sources(PARSERS src/byte_io.cpp src/grid_io.cpp src/mesh.cpp src/ply_format.cpp src/point_cloud.cpp)
install(TARGETS gpis_inputs EXPORT gpisTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(GPIS_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
