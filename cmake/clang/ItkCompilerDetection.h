// Force-included into the ITK-using file when compiling with clang (sanitizer and fuzz builds).
// Debian's ITK 5.2 ships an itk_compiler_detection.h generated for GCC only: under clang it stops
// with "#error Unsupported compiler". Clang 14 supports every C++ feature that file tests for at
// GCC 12, so it is read as GCC 12 once, and the compiler's own macros are restored after it.
#pragma once
#pragma push_macro("__clang__")
#pragma push_macro("__GNUC__")
#pragma push_macro("__GNUC_MINOR__")
#undef __clang__
#undef __GNUC__
#undef __GNUC_MINOR__
#define __GNUC__ 12
#define __GNUC_MINOR__ 2
#include <itk_compiler_detection.h>
#pragma pop_macro("__GNUC_MINOR__")
#pragma pop_macro("__GNUC__")
#pragma pop_macro("__clang__")
