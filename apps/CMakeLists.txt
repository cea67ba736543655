add_subdirectory(vdbslab)
