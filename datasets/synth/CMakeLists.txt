tb_add_library(tb_synth
  SRCS
    head.cpp
    motion.cpp
    speech.cpp
    synth.cpp
  DEPS tb_formats tb_datasets  # the layout table: ids and wav paths as the loaders read them
  PRIVATE_DEPS ${FLITE_SLT_LIB} ${FLITE_RMS_LIB} ${FLITE_AWB_LIB} ${FLITE_USENGLISH_LIB} ${FLITE_CMULEX_LIB} ${FLITE_LIB} m
    Threads::Threads nlohmann_json::nlohmann_json)
target_include_directories(tb_synth PRIVATE ${FLITE_INCLUDE_DIR})
