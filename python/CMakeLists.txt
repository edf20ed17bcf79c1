# The `gpis` Python module (issue 18): pybind11 bindings (src/*.cpp, a few translation units)
# and the pure-Python package layer (gpis/*.py). In the build tree the package is
# <build>/python/gpis, so PYTHONPATH=<build>/python imports it (scripts/test.sh does that);
# `cmake --install` puts it in <prefix>/${GPIS_PYTHON_INSTALL_DIR} (docs/python.md).
# NO_EXTRAS: without pybind11's default -flto, whose serial link step cost more CI time than the
# three translation units themselves; the binary is still stripped in Release.
file(GLOB GPIS_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(gpis_python MODULE NO_EXTRAS ${GPIS_PYTHON_SOURCES})
if(CMAKE_BUILD_TYPE MATCHES "^(Release|MinSizeRel)$")
  pybind11_strip(gpis_python)
endif()
target_link_libraries(gpis_python PRIVATE gpis_pipeline gpis_grasp gpis_inputs gpis_gp nlohmann_json::nlohmann_json
  OpenMP::OpenMP_CXX)
set_target_properties(gpis_python PROPERTIES OUTPUT_NAME _native
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/gpis)
gpis_configure_target(gpis_python)

file(GLOB GPIS_PYTHON_PACKAGE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gpis/*.py)
foreach(f ${GPIS_PYTHON_PACKAGE})
  get_filename_component(name ${f} NAME)
  configure_file(${f} ${CMAKE_CURRENT_BINARY_DIR}/gpis/${name} COPYONLY)
endforeach()

set(GPIS_PYTHON_INSTALL_DIR "lib/python3/dist-packages" CACHE STRING
    "Where `cmake --install` puts the gpis package, relative to the prefix (Debian's path for /usr)")
install(TARGETS gpis_python LIBRARY DESTINATION ${GPIS_PYTHON_INSTALL_DIR}/gpis)
install(FILES ${GPIS_PYTHON_PACKAGE} DESTINATION ${GPIS_PYTHON_INSTALL_DIR}/gpis)
