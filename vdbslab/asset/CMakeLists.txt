target_sources(vdbslab PRIVATE Asset.cpp)
