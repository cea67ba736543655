# The library. One folder per pipeline stage, each adding its sources with target_sources():
#   util -> io -> segment -> asset -> slab -> render -> bench; phantom makes the built-in test data.
add_library(vdbslab)
add_library(vdbslab::vdbslab ALIAS vdbslab)
target_include_directories(vdbslab PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(vdbslab PRIVATE -Wall -Wextra -Wpedantic)
# Calls inside the library bind locally: nothing interposes its symbols, and GCC otherwise calls
# header-inline helpers of the ray caster's per-sample loop through the PLT instead of inlining.
target_compile_options(vdbslab PRIVATE $<$<CXX_COMPILER_ID:GNU>:-fno-semantic-interposition>)
target_compile_definitions(vdbslab PRIVATE VDBSLAB_VERSION_STRING="${PROJECT_VERSION}")
target_link_libraries(vdbslab PUBLIC OpenVDB::openvdb TBB::tbb
  PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB)

foreach(stage util io segment asset phantom slab render bench)
  add_subdirectory(${stage})
endforeach()

set_target_properties(vdbslab PROPERTIES VERSION ${PROJECT_VERSION} VISIBILITY_INLINES_HIDDEN ON
  SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

install(TARGETS vdbslab EXPORT vdbslabTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT Development
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT Development)
