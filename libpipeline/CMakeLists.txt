# gpis::pipeline — the end-to-end job (fit an object, evaluate a grasp, report JSON) and batch
# execution of many (object, grasp) items over threads. MPI transport lives in the app.
file(GLOB GPIS_PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(gpis_pipeline ${GPIS_PIPELINE_SOURCES})
add_library(gpis::pipeline ALIAS gpis_pipeline)
set_target_properties(gpis_pipeline PROPERTIES EXPORT_NAME pipeline OUTPUT_NAME gpis_pipeline)
target_include_directories(gpis_pipeline PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gpis_pipeline PUBLIC gpis_grasp gpis_inputs gpis_gp nlohmann_json::nlohmann_json
  PRIVATE OpenMP::OpenMP_CXX Threads::Threads)
gpis_configure_target(gpis_pipeline)
gpis_fuzzed_sources(PARSERS src/manifest.cpp src/result_log.cpp)
install(TARGETS gpis_pipeline EXPORT gpisTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(GPIS_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
