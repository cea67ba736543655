target_sources(vdbslab PRIVATE ConnectedComponents.cpp DistanceTransform.cpp LumenSegmentation.cpp Centerline.cpp CenterlineIO.cpp CenterlinePath.cpp)
