# gpis_configure_target(<target>): warnings, optimisation and sanitizer flags
# for the project's own code. Third-party headers come in as SYSTEM includes.
function(gpis_configure_target target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
    -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wunused -Woverloaded-virtual
    -Wconversion-null -Wdouble-promotion -Wformat=2)
  if(GPIS_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(GPIS_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
  endif()
  if(GPIS_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

# gpis_fuzzed_sources(PARSERS <file>... [NUMERIC <file>...]): in a GPIS_FUZZ build, the files the
# fuzz targets aim at get libFuzzer's coverage instrumentation: full (-fsanitize=fuzzer-no-link:
# edge counters and comparison tracing, which finds keywords and magic numbers) for the PARSERS,
# edge counters only for NUMERIC code (the comparison callbacks would slow the test suite, which
# runs in the same build). Call it in the folder that defines the files' target.
function(gpis_fuzzed_sources)
  if(NOT GPIS_FUZZ)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "PARSERS;NUMERIC" ${ARGN})
  if(ARG_PARSERS)
    set_source_files_properties(${ARG_PARSERS} PROPERTIES COMPILE_OPTIONS -fsanitize=fuzzer-no-link)
  endif()
  if(ARG_NUMERIC)
    set_source_files_properties(${ARG_NUMERIC} PROPERTIES COMPILE_OPTIONS -fsanitize-coverage=inline-8bit-counters,pc-table)
  endif()
endfunction()
