tb_add_library(tb_core
  SRCS
    alignment.cpp
    atomic_file.cpp
    buffer_pool.cpp
    digest.cpp
    error.cpp
    interrupt.cpp
    json_text.cpp
    landmarks.cpp
    progress.cpp
    provenance.cpp
    strings.cpp
    topology.cpp
    vertex_sequence.cpp
    vertex_set.cpp
  DEPS Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json PkgConfig::XXHASH)
add_dependencies(tb_core tb_git_hash)
target_include_directories(tb_core PUBLIC ${PROJECT_BINARY_DIR})
target_compile_definitions(tb_core PRIVATE TB_VERSION_STRING="${PROJECT_VERSION}")
