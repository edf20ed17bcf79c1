# FindCHOLMOD: Debian's SuiteSparse 5.12 ships no CMake config, so find it by hand.
# Defines CHOLMOD_FOUND, CHOLMOD_INCLUDE_DIR, CHOLMOD_LIBRARIES and the imported
# target SuiteSparse::CHOLMOD (cholmod + amd + camd + colamd + ccolamd + suitesparseconfig).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(CHOLMOD_LIBRARY cholmod)
foreach(dep amd camd colamd ccolamd suitesparseconfig)
  find_library(CHOLMOD_${dep}_LIBRARY ${dep})
endforeach()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(CHOLMOD REQUIRED_VARS CHOLMOD_LIBRARY CHOLMOD_INCLUDE_DIR
  CHOLMOD_amd_LIBRARY CHOLMOD_colamd_LIBRARY CHOLMOD_suitesparseconfig_LIBRARY)
if(CHOLMOD_FOUND AND NOT TARGET SuiteSparse::CHOLMOD)
  set(CHOLMOD_LIBRARIES ${CHOLMOD_LIBRARY} ${CHOLMOD_amd_LIBRARY} ${CHOLMOD_camd_LIBRARY}
      ${CHOLMOD_colamd_LIBRARY} ${CHOLMOD_ccolamd_LIBRARY} ${CHOLMOD_suitesparseconfig_LIBRARY})
  add_library(SuiteSparse::CHOLMOD INTERFACE IMPORTED)
  set_target_properties(SuiteSparse::CHOLMOD PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${CHOLMOD_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${CHOLMOD_LIBRARIES}")
endif()
mark_as_advanced(CHOLMOD_INCLUDE_DIR CHOLMOD_LIBRARY)
