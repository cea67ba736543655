# The CTest test `embedding_package`: installs vdbslab's build into a fresh prefix, builds the
# tests/embedding project against it (find_package(vdbslab) via CMAKE_PREFIX_PATH) and runs it.
#   cmake -DVDBSLAB_BUILD_DIR=<build> -DEMBEDDING_SOURCE_DIR=<src>/tests/embedding -DWORK_DIR=<dir>
#         [-DCONFIG=Release] [-DGENERATOR=...] [-DCXX_COMPILER=...] -P run_embedding_test.cmake
# Everything it makes lies under WORK_DIR (emptied first).
cmake_minimum_required(VERSION 3.20)

foreach(var VDBSLAB_BUILD_DIR EMBEDDING_SOURCE_DIR WORK_DIR)
  if(NOT ${var})
    message(FATAL_ERROR "run_embedding_test.cmake: -D${var}=... is required")
  endif()
endforeach()
if(NOT CONFIG)
  set(CONFIG Release)
endif()
set(prefix "${WORK_DIR}/prefix")
set(build "${WORK_DIR}/build")
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

# run(<step> <command...>): runs the command, fails the test with its output when it fails.
function(run step)
  message(STATUS "embedding: ${step}")
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "embedding: ${step} failed (${rc}):\n${out}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

# The library, its headers and package files: all a C++ user needs (not the command or Python).
run("install Development into ${prefix}" "${CMAKE_COMMAND}" --install "${VDBSLAB_BUILD_DIR}"
    --prefix "${prefix}" --config "${CONFIG}" --component Development)

set(configure_args -S "${EMBEDDING_SOURCE_DIR}" -B "${build}" "-DCMAKE_PREFIX_PATH=${prefix}"
    "-DCMAKE_BUILD_TYPE=${CONFIG}" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
if(GENERATOR)
  list(APPEND configure_args -G "${GENERATOR}")
endif()
if(CXX_COMPILER)
  list(APPEND configure_args "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}")
endif()
run("configure tests/embedding" "${CMAKE_COMMAND}" ${configure_args})

# It must have used the package just installed, not some other vdbslab.
file(STRINGS "${build}/CMakeCache.txt" found REGEX "^vdbslab_DIR:")
string(REGEX REPLACE "^vdbslab_DIR:[A-Z]+=" "" found "${found}")
file(REAL_PATH "${found}" found)
file(REAL_PATH "${prefix}" real_prefix)
string(FIND "${found}" "${real_prefix}/" at)
if(NOT at EQUAL 0)
  message(FATAL_ERROR "embedding: found vdbslab in '${found}', not under ${prefix}")
endif()

run("build tests/embedding" "${CMAKE_COMMAND}" --build "${build}" --config "${CONFIG}")

set(program "${build}/vdbslab_embedding")
if(NOT EXISTS "${program}" AND EXISTS "${build}/${CONFIG}/vdbslab_embedding")
  set(program "${build}/${CONFIG}/vdbslab_embedding") # multi-configuration generators
endif()
run("run vdbslab_embedding" "${program}")
string(STRIP "${last_output}" last_output)
message(STATUS "embedding: ${last_output}")
