# libFuzzer targets, one per reader (docs/reliability.md). Built with -DVDBSLAB_FUZZ=ON, which needs
# clang and builds the library with -fsanitize=fuzzer-no-link (and ASan + UBSan).
# Each target gets a CTest smoke run over its seed corpus in tests/fuzz/corpus/<name> plus a fixed
# number of mutations from a fixed seed (-seed=1 -runs=N, about 30 s each on 2 cores): the same
# inputs on every run, so CI is reproducible; the long runs (tests/fuzz/run-long.sh) explore.
# fuzz_dicom's and fuzz_asset's mutation sequences vary a little between runs (threaded reading
# makes their coverage vary), so their smoke runs are reproducible in length, not input by input.
# New inputs go to a scratch corpus in the build folder, crashes to build/tests/fuzz/artifacts/.
set(_artifacts ${CMAKE_CURRENT_BINARY_DIR}/artifacts)
file(MAKE_DIRECTORY ${_artifacts})

# vdbslab_fuzz_target(<name> <smoke runs> <sources...>)
function(vdbslab_fuzz_target name runs)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE vdbslab)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus/${name})
  add_test(NAME ${name}_smoke
    COMMAND sh -c "rm -rf '${work}' && mkdir -p '${work}' && exec '$<TARGET_FILE:${name}>' -seed=1 -runs=${runs} -rss_limit_mb=2048 -timeout=60 -print_final_stats=1 -artifact_prefix='${_artifacts}/${name}-' '${work}' '${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}'")
  set_tests_properties(${name}_smoke PROPERTIES LABELS fuzz TIMEOUT 600)
endfunction()

vdbslab_fuzz_target(fuzz_nifti 10000 fuzz_nifti.cpp)
vdbslab_fuzz_target(fuzz_meta_nrrd 400 fuzz_meta_nrrd.cpp)
vdbslab_fuzz_target(fuzz_dicom 4000 fuzz_dicom.cpp DicomSynth.cpp)
target_link_libraries(fuzz_dicom PRIVATE gdcmMSFF)
set_source_files_properties(DicomSynth.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON) # GDCM alone
vdbslab_fuzz_target(fuzz_asset 1500 fuzz_asset.cpp)
vdbslab_fuzz_target(fuzz_text 30000 fuzz_text.cpp)
