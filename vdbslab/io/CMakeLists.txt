target_sources(vdbslab PRIVATE VolumeIO.cpp FileChecks.cpp DicomSeriesReader.cpp DicomStructureCheck.cpp
  ItkVolumeIO.cpp MetaImageReader.cpp)
# GDCM's headers break when included after OpenVDB's (bswap_32): GDCM lives alone in its own .cpp.
# Never merged into a unity-build batch either, for the same reason. (Source properties set in this
# folder must name the target's folder to reach the target.)
set_property(SOURCE DicomSeriesReader.cpp TARGET_DIRECTORY vdbslab PROPERTY SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(vdbslab PRIVATE gdcmMSFF gdcmDSED gdcmCommon)
# ITK only in ItkVolumeIO.cpp; linked privately, so its include folders stay out of the interface.
target_link_libraries(vdbslab PRIVATE ${ITK_LIBRARIES})
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang") # Debian's ITK headers accept GCC only (see the header)
  set_property(SOURCE ItkVolumeIO.cpp TARGET_DIRECTORY vdbslab APPEND PROPERTY COMPILE_OPTIONS
    -include "${PROJECT_SOURCE_DIR}/cmake/clang/ItkCompilerDetection.h")
endif()
