# Unit tests: one GoogleTest file per library header (tests/unit/test_<Header>.cpp); CLI tests run
# the vdbslab command on bad and good inputs; Python tests run Debian's pyopenvdb on our assets.
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(vdbslab_test_support STATIC support/TestSupport.cpp)
target_include_directories(vdbslab_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(vdbslab_test_support PUBLIC vdbslab GTest::gtest)
target_compile_definitions(vdbslab_test_support PUBLIC
  VDBSLAB_SHARED_DATA="${VDBSLAB_SHARED_DATA}"
  VDBSLAB_TEST_OUTPUT="${CMAKE_CURRENT_BINARY_DIR}/output"
  VDBSLAB_CLI="$<TARGET_FILE:vdbslab_cli>")
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/output)

# vdbslab_unit_test(<name> <sources...>): one executable, its tests discovered into CTest.
function(vdbslab_unit_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE vdbslab_test_support GTest::gtest_main)
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

vdbslab_unit_test(test_volume unit/test_Volume.cpp)
vdbslab_unit_test(test_volume_io unit/test_VolumeIO.cpp unit/test_VolumeIOCorrupt.cpp)
vdbslab_unit_test(test_lumen_segmentation unit/test_LumenSegmentation.cpp)
vdbslab_unit_test(test_asset unit/test_Asset.cpp)
vdbslab_unit_test(test_phantom unit/test_Phantom.cpp)
vdbslab_unit_test(test_cli cli/test_cli.cpp cli/test_bad_input.cpp cli/test_bad_paths.cpp
                  cli/test_memory_budget.cpp)
add_dependencies(test_cli vdbslab_cli)

# Stock tools must read our assets: Debian's pyopenvdb (python3-openvdb) and vdb_print.
add_test(NAME python_interop
  COMMAND /usr/bin/python3 -m pytest -q ${CMAKE_CURRENT_SOURCE_DIR}/python
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(python_interop PROPERTIES
  ENVIRONMENT "VDBSLAB_CLI=$<TARGET_FILE:vdbslab_cli>;VDBSLAB_TEST_OUTPUT=${CMAKE_CURRENT_BINARY_DIR}/output;VDBSLAB_SHARED_DATA=${VDBSLAB_SHARED_DATA}"
  TIMEOUT 600)
vdbslab_unit_test(test_slab_set unit/test_SlabSet.cpp)
vdbslab_unit_test(test_slab_figure unit/test_SlabFigure.cpp)
vdbslab_unit_test(test_visibility unit/test_Visibility.cpp)
vdbslab_unit_test(test_centerline unit/test_Centerline.cpp)
vdbslab_unit_test(test_camera unit/test_Camera.cpp unit/test_FrameMemory.cpp)
vdbslab_unit_test(test_transfer_function unit/test_TransferFunction.cpp unit/test_TransferFunctionFile.cpp)
vdbslab_unit_test(test_reference_renderer unit/test_ReferenceRenderer.cpp unit/test_ReferenceRendererAccuracy.cpp
  unit/test_SkipStructure.cpp unit/test_RayBeam.cpp unit/test_RayPacket.cpp unit/test_LightingBatch.cpp)
# Its scalar definition must round as the library's lighting does (no fused multiply-add).
set_source_files_properties(unit/test_LightingBatch.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")
vdbslab_unit_test(test_slab_renderer unit/test_SlabRenderer.cpp unit/test_SlabRendererExactCasts.cpp)
vdbslab_unit_test(test_warp_mesh unit/test_WarpMesh.cpp)
# Internal headers include each other from the library's source root ("render/WarpMesh.h").
target_include_directories(test_warp_mesh PRIVATE ${PROJECT_SOURCE_DIR}/vdbslab)
vdbslab_unit_test(test_slab_image unit/test_SlabImage.cpp unit/test_HoleFill.cpp unit/test_NearField.cpp)
target_include_directories(test_slab_image PRIVATE ${PROJECT_SOURCE_DIR}/vdbslab)
vdbslab_unit_test(test_slab_image_store unit/test_SlabImageStore.cpp)
vdbslab_unit_test(test_slab_renderer_stability unit/test_SlabRendererStability.cpp)
vdbslab_unit_test(test_default_view unit/test_DefaultView.cpp)

# The installed package from another CMake project: installs this build into a prefix under the
# build folder, builds tests/embedding against it and runs it (docs/embedding.md).
add_test(NAME embedding_package
  COMMAND ${CMAKE_COMMAND}
    "-DVDBSLAB_BUILD_DIR=${PROJECT_BINARY_DIR}"
    "-DEMBEDDING_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/embedding"
    "-DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/embedding"
    "-DCONFIG=$<CONFIG>"
    "-DGENERATOR=${CMAKE_GENERATOR}"
    "-DCXX_COMPILER=${CMAKE_CXX_COMPILER}"
    -P ${CMAKE_CURRENT_SOURCE_DIR}/embedding/run_embedding_test.cmake)
set_tests_properties(embedding_package PROPERTIES TIMEOUT 900)

# The AVX2 copy of the reference caster's march (GCC or Clang on x86-64) must not leak AVX2 code
# into baseline functions of the library (tests/check-avx2-isolation.sh, vdbslab/render/ReferenceTileAvx2.cpp).
if(CMAKE_CXX_COMPILER_ID MATCHES "^(GNU|Clang)$" AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  add_test(NAME avx2_march_isolated COMMAND sh "${CMAKE_CURRENT_SOURCE_DIR}/check-avx2-isolation.sh" "$<TARGET_FILE:vdbslab>")
endif()

# docs/cli-reference.md must be the current --help of every command (scripts/cli-reference.sh).
add_test(NAME cli_reference_current
  COMMAND sh -c "'${PROJECT_SOURCE_DIR}/scripts/cli-reference.sh' '$<TARGET_FILE:vdbslab_cli>' > '${CMAKE_CURRENT_BINARY_DIR}/cli-reference.md' && ${CMAKE_COMMAND} -E compare_files '${CMAKE_CURRENT_BINARY_DIR}/cli-reference.md' '${PROJECT_SOURCE_DIR}/docs/cli-reference.md' || { echo 'docs/cli-reference.md is out of date: run scripts/cli-reference.sh > docs/cli-reference.md'; exit 1; }")
vdbslab_unit_test(test_flythrough_bench unit/test_FlythroughBench.cpp)
vdbslab_unit_test(test_bench_memory unit/test_BenchMemory.cpp)
target_include_directories(test_bench_memory PRIVATE ${PROJECT_SOURCE_DIR}/vdbslab)
vdbslab_unit_test(test_peer_renderers unit/test_PeerRenderers.cpp)
vdbslab_unit_test(test_image unit/test_Image.cpp)
vdbslab_unit_test(test_concurrency unit/test_Concurrency.cpp)
