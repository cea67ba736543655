target_sources(vdbslab PRIVATE SlabBuild.cpp SlabStore.cpp Visibility.cpp SlabFigure.cpp)
