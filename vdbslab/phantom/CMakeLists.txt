target_sources(vdbslab PRIVATE Phantom.cpp ColonPath.cpp)
