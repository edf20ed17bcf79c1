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
