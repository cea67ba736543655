find_package(OpenImageIO REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
target_sources(vdbslab PRIVATE Camera.cpp DefaultView.cpp Image.cpp ReferenceRenderer.cpp SkipStructure.cpp
  TransferFunction.cpp TransferFunctionFile.cpp ImageMetrics.cpp Upsample.cpp SlabImage.cpp WarpMesh.cpp QuadtreeMesh.cpp MipMesh.cpp CpuCompositor.cpp GlCompositor.cpp
  SlabRenderer.cpp SlabImageStore.cpp HoleFill.cpp NearField.cpp FrameMemory.cpp)
target_link_libraries(vdbslab PRIVATE OpenImageIO::OpenImageIO OpenMeshTools OpenMeshCore OpenGL::OpenGL OpenGL::EGL)
# The block store and the tree path of the reference ray caster must round identically (skipping
# bit-identical to exhaustive): no fused multiply-add contraction in these files.
# (Source properties set here must name the target's folder to reach the target.)
# -fno-math-errno: std::sqrt (never of a negative here; errno is never read) then vectorizes,
# for the lighting (LightingBatch.h) and the camera rays (Camera.cpp); the roundings are the same.
set_source_files_properties(ReferenceRenderer.cpp SkipStructure.cpp TARGET_DIRECTORY vdbslab
  PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")
set_source_files_properties(Camera.cpp TARGET_DIRECTORY vdbslab PROPERTIES COMPILE_OPTIONS -fno-math-errno)
# The march again, built for AVX2 and run where the CPU has it: the same bits, about 10 % less time
# (ReferenceTileAvx2.cpp says how baseline callers stay free of AVX2 code). GCC or Clang for x86-64
# (their target pragmas); other builds have the baseline march alone.
if(CMAKE_CXX_COMPILER_ID MATCHES "^(GNU|Clang)$" AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(vdbslab PRIVATE ReferenceTileAvx2.cpp)
  # Its own translation unit in unity builds too: batched after a file that had already included
  # the march's templates, its target pragma would enclose no definition.
  set_source_files_properties(ReferenceTileAvx2.cpp TARGET_DIRECTORY vdbslab PROPERTIES
    COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno" SKIP_UNITY_BUILD_INCLUSION ON)
  target_compile_definitions(vdbslab PRIVATE VDBSLAB_HAVE_AVX2_TILES=1)
endif()
