cmake_minimum_required(VERSION 3.20)
project(vdbslab VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Slab-based real-time volume rendering for virtual colonoscopy on OpenVDB")

option(VDBSLAB_BUILD_APPS "Build the vdbslab command" ON)
option(VDBSLAB_BUILD_TESTS "Build the unit and CLI tests" ON)
option(VDBSLAB_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(VDBSLAB_BUILD_PYTHON "Build the Python module" OFF)
option(VDBSLAB_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(VDBSLAB_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# Debian ships OpenVDB's FindOpenVDB module in its cmake/OpenVDB folder.
list(APPEND CMAKE_MODULE_PATH "/usr/lib/x86_64-linux-gnu/cmake/OpenVDB" "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
find_package(OpenVDB REQUIRED COMPONENTS openvdb)
find_package(TBB REQUIRED)
find_package(GDCM REQUIRED)
find_package(ITK REQUIRED COMPONENTS ITKCommon ITKIOImageBase ITKIONIFTI ITKIOMeta ITKIONRRD)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)

set(VDBSLAB_SHARED_DATA "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder with the shared real data sets (ct-dicom-j2k, colon-gca60)")

add_subdirectory(vdbslab)
if(VDBSLAB_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(VDBSLAB_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VDBSLAB_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(VDBSLAB_BUILD_PYTHON)
  add_subdirectory(python_bindings)
endif()

# Exported package: find_package(vdbslab) + target vdbslab::vdbslab.
include(CMakePackageConfigHelpers)
include(GNUInstallDirs)
install(DIRECTORY include/vdbslab DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT vdbslabTargets NAMESPACE vdbslab:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbslab)
configure_package_config_file(cmake/vdbslabConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/vdbslabConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbslab)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vdbslabConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vdbslabConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/vdbslabConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vdbslab)
