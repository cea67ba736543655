target_sources(vdbslab PRIVATE Asset.cpp AssetInfo.cpp Convert.cpp VdbStreamCheck.cpp)
