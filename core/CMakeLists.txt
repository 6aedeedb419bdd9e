tb_add_library(tb_core
  SRCS
    alignment.cpp
    atomic_file.cpp
    buffer_pool.cpp
    digest.cpp digest_sse2.cpp digest_avx2.cpp  # xxh3, SSE2 and AVX2 kernels
    error.cpp
    input_file.cpp
    interrupt.cpp
    json_text.cpp
    landmarks.cpp
    plugin_loader.cpp   # dlopen of talkbench's plugins (model, render), found beside the binary or in the build tree
    progress.cpp
    provenance.cpp
    strings.cpp
    topology.cpp
    vertex_sequence.cpp
    vertex_set.cpp
  DEPS Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
# Test binaries elsewhere in the build tree find the plugins here.
set_source_files_properties(plugin_loader.cpp PROPERTIES
  COMPILE_DEFINITIONS "TB_BUILD_DIR_COMPILED=\"${PROJECT_BINARY_DIR}\"")
# xxHash is used from its header (libxxhash-dev), compiled into the two kernels.
target_include_directories(tb_core PRIVATE ${XXHASH_INCLUDE_DIRS})
set_source_files_properties(digest_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
set_source_files_properties(digest_sse2.cpp digest_avx2.cpp PROPERTIES COMPILE_DEFINITIONS "XXH_STATIC_LINKING_ONLY")
add_dependencies(tb_core tb_git_hash)
target_include_directories(tb_core PUBLIC ${PROJECT_BINARY_DIR})
target_compile_definitions(tb_core PRIVATE TB_VERSION_STRING="${PROJECT_VERSION}")
