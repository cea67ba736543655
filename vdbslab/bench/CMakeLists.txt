find_package(OpenImageIO REQUIRED)
target_sources(vdbslab PRIVATE BenchMemory.cpp BenchReportFiles.cpp FlythroughBench.cpp PeerRenderers.cpp SpeedErrorPlot.cpp)
# Where findVtkPeerScript() looks last: benchmarks/vtk_peer.py of this source tree.
# Its own translation unit in unity builds, so that the definition reaches it.
set_source_files_properties(PeerRenderers.cpp TARGET_DIRECTORY vdbslab PROPERTIES
  COMPILE_DEFINITIONS "VDBSLAB_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\"" SKIP_UNITY_BUILD_INCLUSION ON)
