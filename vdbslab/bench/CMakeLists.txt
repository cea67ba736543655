find_package(OpenImageIO REQUIRED)
target_sources(vdbslab PRIVATE FlythroughBench.cpp SpeedErrorPlot.cpp)
