# The split JSON files are embedded into the library (embedded_splits.cpp).
set(TB_SPLIT_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/splits/biwi-test-a.json
  ${CMAKE_CURRENT_SOURCE_DIR}/splits/biwi-test-b.json
  ${CMAKE_CURRENT_SOURCE_DIR}/splits/esd-default.json
  ${CMAKE_CURRENT_SOURCE_DIR}/splits/ljspeech-2k.json
  ${CMAKE_CURRENT_SOURCE_DIR}/splits/vocaset-faceformer.json
  ${CMAKE_CURRENT_SOURCE_DIR}/splits/vocaset-paper-80-10-10.json)
tb_embed_json(TB_SPLITS_CPP SYMBOL embedded_splits FILES ${TB_SPLIT_FILES} COMMENT "Embedding dataset splits")

tb_add_library(tb_datasets
  SRCS
    dataset.cpp
    family.cpp
    loader_common.cpp
    processed.cpp
    vocaset.cpp
    biwi.cpp
    esd.cpp
    ljspeech.cpp
    split.cpp
    inspect_dir.cpp
    ${TB_SPLITS_CPP}
  DEPS tb_formats nlohmann_json::nlohmann_json)
