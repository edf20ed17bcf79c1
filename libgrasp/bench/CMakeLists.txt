# Benchmarks of libgrasp: each bench_*.cpp is a program that prints JSON (see docs/benchmarks.md).
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE gpis_grasp nlohmann_json::nlohmann_json OpenBLAS::OpenBLAS Threads::Threads)
  if(TARGET gpis_inputs)  # bundled objects for the GP-based benchmarks (com, table1)
    target_link_libraries(${name} PRIVATE gpis_inputs)
  endif()
  gpis_configure_target(${name})
endforeach()
# bench_grasp times what `gpis grasp` and `gpis rank` call: the job stages of libpipeline
# (defined after libgrasp; CMake resolves the name when it generates).
target_link_libraries(bench_grasp PRIVATE gpis_pipeline)
