target_sources(vdbslab PRIVATE Error.cpp AtomicFile.cpp Volume.cpp Version.cpp)
