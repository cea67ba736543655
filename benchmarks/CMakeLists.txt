# Benchmarks print figures (never pass/fail on time). See docs/performance.md.
add_executable(bench_convert bench_convert.cpp)
target_link_libraries(bench_convert PRIVATE vdbslab)
add_executable(bench_slabs bench_slabs.cpp)
target_link_libraries(bench_slabs PRIVATE vdbslab)
add_executable(bench_reference_peers bench_reference_peers.cpp)
target_link_libraries(bench_reference_peers PRIVATE vdbslab)
add_executable(bench_slab_render bench_slab_render.cpp)
target_link_libraries(bench_slab_render PRIVATE vdbslab)
