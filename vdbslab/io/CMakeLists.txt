target_sources(vdbslab PRIVATE VolumeIO.cpp FileChecks.cpp DicomSeriesReader.cpp ItkVolumeIO.cpp)
# GDCM's headers break when included after OpenVDB's (bswap_32): GDCM lives alone in its own .cpp.
set_property(SOURCE DicomSeriesReader.cpp APPEND PROPERTY INCLUDE_DIRECTORIES "${GDCM_INCLUDE_DIRS}")
target_link_libraries(vdbslab PRIVATE gdcmMSFF gdcmDSED gdcmCommon)
# ITK only in ItkVolumeIO.cpp; its include folders must not leak into the public interface.
set_property(SOURCE ItkVolumeIO.cpp APPEND PROPERTY INCLUDE_DIRECTORIES "${ITK_INCLUDE_DIRS}")
target_link_libraries(vdbslab PRIVATE ${ITK_LIBRARIES})
