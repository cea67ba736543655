target_sources(vdbslab PRIVATE ConnectedComponents.cpp OutsideAirNecks.cpp FluidLevels.cpp DistanceTransform.cpp LumenSegmentation.cpp Centerline.cpp CenterlineIO.cpp CenterlinePath.cpp)
