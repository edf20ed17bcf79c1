# libFuzzer targets (GPIS_FUZZ=ON, clang): one per file parser and the model
# loader. scripts/fuzz.sh builds and runs them; seeds come from
# tests/fuzz/make_seeds.py; crash inputs are kept under regressions/<target>/
# and replayed by tests/gp/test_fuzz_regressions.cpp in the normal build.
set(GPIS_FUZZ_TARGETS fuzz_csv_training fuzz_csv_points fuzz_model_json)
if(TARGET gpis_inputs)
  list(APPEND GPIS_FUZZ_TARGETS fuzz_text_grid fuzz_npy fuzz_point_cloud fuzz_mesh)
endif()
foreach(target IN LISTS GPIS_FUZZ_TARGETS)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE gpis_gp)
  if(target MATCHES "grid|npy|cloud|mesh")
    target_link_libraries(${target} PRIVATE gpis_inputs)
  endif()
  gpis_configure_target(${target})
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
add_custom_target(gpis_fuzzers DEPENDS ${GPIS_FUZZ_TARGETS})
