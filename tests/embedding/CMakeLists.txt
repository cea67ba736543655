# A program that embeds vdbslab the way a user's project does: against an installed package
# (find_package(vdbslab) + vdbslab::vdbslab), nothing from vdbslab's source or build tree.
# Built and run by the CTest test `embedding_package` (run_embedding_test.cmake); by hand:
#   cmake --install build --prefix /tmp/vdbslab-install
#   cmake -S tests/embedding -B /tmp/embedding -DCMAKE_PREFIX_PATH=/tmp/vdbslab-install
#   cmake --build /tmp/embedding && /tmp/embedding/vdbslab_embedding
cmake_minimum_required(VERSION 3.20)
project(vdbslab_embedding LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The GL-framebuffer render: the slab renderer drawing into this program's own OpenGL framebuffer.
option(EMBEDDING_WITH_GL "Also render into an OpenGL framebuffer (needs EGL and OpenGL)" ON)

find_package(vdbslab REQUIRED)

add_executable(vdbslab_embedding main.cpp)
target_link_libraries(vdbslab_embedding PRIVATE vdbslab::vdbslab)
target_compile_options(vdbslab_embedding PRIVATE -Wall -Wextra)

if(EMBEDDING_WITH_GL)
  find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
  target_link_libraries(vdbslab_embedding PRIVATE OpenGL::OpenGL OpenGL::EGL)
  target_compile_definitions(vdbslab_embedding PRIVATE EMBEDDING_WITH_GL=1)
endif()
