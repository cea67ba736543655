cmake_minimum_required(VERSION 3.20)
project(vdbslab VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Slab-based real-time volume rendering for virtual colonoscopy on OpenVDB")

option(VDBSLAB_BUILD_APPS "Build the vdbslab command" ON)
option(VDBSLAB_BUILD_TESTS "Build the unit and CLI tests" ON)
option(VDBSLAB_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(VDBSLAB_BUILD_PYTHON "Build the Python module" OFF)
# VDBSLAB_SANITIZE: OFF, ON or "address" (AddressSanitizer + UndefinedBehaviorSanitizer), or
# "thread" (ThreadSanitizer). VDBSLAB_FUZZ (clang, with address) adds the libFuzzer targets.
set(VDBSLAB_SANITIZE OFF CACHE STRING "Sanitizers: OFF, ON/address (ASan + UBSan), thread (TSan)")
option(VDBSLAB_FUZZ "Build the libFuzzer targets in tests/fuzz (clang; implies VDBSLAB_SANITIZE=address)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(VDBSLAB_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "VDBSLAB_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  set(VDBSLAB_SANITIZE address)
  # Coverage instrumentation for the fuzzers; the ASan runtime supplies the callbacks elsewhere.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(VDBSLAB_SANITIZE)
  add_compile_definitions(VDBSLAB_CHECK_FRAMES) # render/FrameCheck.h
endif()
if(VDBSLAB_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
elseif(VDBSLAB_SANITIZE)
  # UBSan stays recoverable so that tests/sanitizer/ubsan.supp can silence reports inside system
  # headers; UBSAN_OPTIONS=halt_on_error=1 (scripts/sanitize.sh) still stops at the first other one.
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# libvdbslab is shared unless -DBUILD_SHARED_LIBS=OFF. FindOpenVDB sets BUILD_SHARED_LIBS ON in
# our scope (for Boost), so the choice is kept aside and restored after it.
option(BUILD_SHARED_LIBS "Build libvdbslab as a shared library (OFF: static)" ON)
set(_vdbslab_build_shared ${BUILD_SHARED_LIBS})

# Debian ships OpenVDB's FindOpenVDB module (and the FindTBB it uses) in its cmake/OpenVDB folder;
# the installed vdbslabConfig.cmake puts the same folder on CMAKE_MODULE_PATH.
find_path(VDBSLAB_OPENVDB_MODULE_DIR FindOpenVDB.cmake
  PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB /usr/local/lib/cmake/OpenVDB /usr/lib/cmake/OpenVDB
  NO_DEFAULT_PATH DOC "Folder with OpenVDB's FindOpenVDB.cmake (Debian: /usr/lib/<arch>/cmake/OpenVDB)")
if(VDBSLAB_OPENVDB_MODULE_DIR)
  list(APPEND CMAKE_MODULE_PATH "${VDBSLAB_OPENVDB_MODULE_DIR}")
endif()
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
find_package(OpenVDB REQUIRED COMPONENTS openvdb)
set(BUILD_SHARED_LIBS ${_vdbslab_build_shared})
find_package(TBB REQUIRED)
find_package(GDCM REQUIRED)
# The ITK modules the library links (also in vdbslabConfig.cmake for a static libvdbslab).
set(VDBSLAB_ITK_COMPONENTS ITKCommon ITKIOImageBase ITKIONIFTI ITKIOMeta ITKIONRRD)
find_package(ITK REQUIRED COMPONENTS ${VDBSLAB_ITK_COMPONENTS})
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)

# Before the subdirectories: their install() rules use CMAKE_INSTALL_{LIB,BIN,INCLUDE}DIR.
include(GNUInstallDirs)

set(VDBSLAB_SHARED_DATA "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder with the shared real data sets (ct-dicom-j2k, colon-gca60)")

add_subdirectory(vdbslab)
if(VDBSLAB_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(VDBSLAB_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  if(VDBSLAB_FUZZ)
    add_subdirectory(tests/fuzz)
  endif()
endif()
if(VDBSLAB_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(VDBSLAB_BUILD_PYTHON)
  add_subdirectory(python_bindings)
endif()

# Exported package: find_package(vdbslab) + target vdbslab::vdbslab (see docs/embedding.md).
# Install components: Development (headers, library, CMake package), Runtime (the vdbslab
# command), Python (the module); `cmake --install build --prefix P` installs all three.
include(CMakePackageConfigHelpers)
install(DIRECTORY include/vdbslab DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT Development)
install(EXPORT vdbslabTargets NAMESPACE vdbslab:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbslab
  COMPONENT Development)
# The command's imported target comes with the command (vdbslabConfig.cmake includes it if there).
if(TARGET vdbslab_cli)
  install(EXPORT vdbslabCliTargets NAMESPACE vdbslab:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbslab
    COMPONENT Runtime)
  # `vdbslab bench` times VTK through this script (findVtkPeerScript looks in share/vdbslab).
  install(FILES benchmarks/vtk_peer.py DESTINATION ${CMAKE_INSTALL_DATADIR}/vdbslab COMPONENT Runtime)
endif()
# What vdbslabConfig.cmake must find again: a static libvdbslab also needs its private libraries.
get_target_property(_vdbslab_type vdbslab TYPE)
if(_vdbslab_type STREQUAL "STATIC_LIBRARY")
  set(VDBSLAB_STATIC_LIBRARY ON)
else()
  set(VDBSLAB_STATIC_LIBRARY OFF)
endif()
configure_package_config_file(cmake/vdbslabConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/vdbslabConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbslab)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vdbslabConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vdbslabConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/vdbslabConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbslab COMPONENT Development)
