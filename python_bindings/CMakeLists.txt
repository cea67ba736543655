# The Python module `vdbslab` (issue 7): pybind11 bindings of the library for Debian's
# /usr/bin/python3. Configure with -DVDBSLAB_BUILD_PYTHON=ON -DPython_EXECUTABLE=/usr/bin/python3;
# the module lands in <build>/python_bindings (PYTHONPATH=<build>/python_bindings).
find_package(Python 3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(vdbslab_python MODULE
  module.cpp
  errors.cpp
  io.cpp
  phantom.cpp
  segment.cpp
  asset.cpp
  slab.cpp
  centerline.cpp
  render.cpp slab_renderer.cpp)
set_target_properties(vdbslab_python PROPERTIES
  OUTPUT_NAME vdbslab
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# The library's objects are linked into the module with their symbols hidden (--exclude-libs)
# instead of linking libvdbslab.so: loaded with dlopen in one group with libopenvdb, any object
# that exports OpenVDB template statics (libvdbslab.so does) interposes them on libopenvdb's own
# references and openvdb::initialize() crashes in Tree::treeType(). (Importing pyopenvdb first,
# or LD_PRELOAD=libopenvdb.so, hid the problem.)
add_library(vdbslab_python_lib STATIC $<TARGET_OBJECTS:vdbslab>)
target_include_directories(vdbslab_python_lib PUBLIC $<TARGET_PROPERTY:vdbslab,INTERFACE_INCLUDE_DIRECTORIES>)
target_link_libraries(vdbslab_python_lib PUBLIC $<TARGET_PROPERTY:vdbslab,LINK_LIBRARIES>)
target_link_libraries(vdbslab_python PRIVATE vdbslab_python_lib nlohmann_json::nlohmann_json Python::NumPy)
# Likewise the module exports PyInit_vdbslab only: OpenVDB's classes have default visibility, so
# their template statics instantiated here would otherwise be exported and interpose libopenvdb's.
target_link_options(vdbslab_python PRIVATE "LINKER:--exclude-libs,ALL"
  "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/module.map")
set_target_properties(vdbslab_python PROPERTIES LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/module.map)
target_compile_options(vdbslab_python PRIVATE -Wall -Wextra)

# Installed next to Debian's other extension modules: lib/python3/dist-packages under /usr (the
# Debian package layout), lib/python3.X/dist-packages under /usr/local (both are on the default
# sys.path of /usr/bin/python3). Override with -DVDBSLAB_PYTHON_INSTALL_DIR=<relative or absolute>.
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(_vdbslab_py_dir "lib/python3/dist-packages")
else()
  set(_vdbslab_py_dir "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages")
endif()
set(VDBSLAB_PYTHON_INSTALL_DIR "${_vdbslab_py_dir}" CACHE STRING
    "Where `make install` puts the vdbslab Python module (relative to CMAKE_INSTALL_PREFIX or absolute)")
install(TARGETS vdbslab_python LIBRARY DESTINATION ${VDBSLAB_PYTHON_INSTALL_DIR} COMPONENT Python)

# pytest on the bindings. VDBSLAB_REQUIRE_BINDINGS makes a module that fails to import an error
# (the same file is skipped by the python_interop test, which runs without the module); pytest's
# exit code 5 (no tests collected) is non-zero and so fails the test too.
if(VDBSLAB_BUILD_TESTS)
  set(_vdbslab_py_env
    "PYTHONPATH=$<TARGET_FILE_DIR:vdbslab_python>"
    "VDBSLAB_REQUIRE_BINDINGS=1"
    "VDBSLAB_TEST_OUTPUT=${CMAKE_CURRENT_BINARY_DIR}/test-output"
    "VDBSLAB_SHARED_DATA=${VDBSLAB_SHARED_DATA}"
    "VDBSLAB_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  if(TARGET vdbslab_cli)
    list(APPEND _vdbslab_py_env "VDBSLAB_CLI=$<TARGET_FILE:vdbslab_cli>")
  endif()
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/test-output)
  add_test(NAME python_bindings
    COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider
            ${PROJECT_SOURCE_DIR}/tests/python/test_bindings.py
            ${PROJECT_SOURCE_DIR}/tests/python/test_bindings_threads.py
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(python_bindings PROPERTIES ENVIRONMENT "${_vdbslab_py_env}" TIMEOUT 900)
endif()
