# The vdbslab command: one file per subcommand.
find_package(CLI11 REQUIRED)
add_executable(vdbslab_cli main.cpp CliCommon.cpp cmd_convert.cpp cmd_info.cpp cmd_phantom.cpp cmd_centerline.cpp cmd_slabs.cpp cmd_render.cpp cmd_flythrough.cpp cmd_bench.cpp FrameRenderer.cpp)
set_target_properties(vdbslab_cli PROPERTIES OUTPUT_NAME vdbslab)
target_link_libraries(vdbslab_cli PRIVATE vdbslab CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(vdbslab_cli PRIVATE -Wall -Wextra)
# Installed next to lib/ of the same prefix: finds a shared libvdbslab there.
set_target_properties(vdbslab_cli PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS vdbslab_cli EXPORT vdbslabCliTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT Runtime)
