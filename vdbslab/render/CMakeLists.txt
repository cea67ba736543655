find_package(OpenImageIO REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
target_sources(vdbslab PRIVATE Camera.cpp DefaultView.cpp Image.cpp ReferenceRenderer.cpp SkipStructure.cpp
  TransferFunction.cpp ImageMetrics.cpp Upsample.cpp SlabImage.cpp WarpMesh.cpp QuadtreeMesh.cpp MipMesh.cpp CpuCompositor.cpp GlCompositor.cpp
  SlabRenderer.cpp SlabImageStore.cpp HoleFill.cpp)
target_link_libraries(vdbslab PRIVATE OpenImageIO::OpenImageIO OpenMeshTools OpenMeshCore OpenGL::OpenGL OpenGL::EGL)
# The block store and the tree path of the reference ray caster must round identically (skipping
# bit-identical to exhaustive): no fused multiply-add contraction in these files.
# (Source properties set here must name the target's folder to reach the target.)
set_source_files_properties(ReferenceRenderer.cpp SkipStructure.cpp TARGET_DIRECTORY vdbslab
  PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
