# tb_speech: the speech and text front ends and the forced aligner (DESIGN.md
# section 1: depends on core and datasets; never on libtorch).
tb_add_library(tb_speech
  SRCS
    audio.cpp mel.cpp                # audio normalisation, the Mel spectrum
    text_norm.cpp g2p.cpp            # text normalisation, lexicon + letter-to-sound (flite)
    aligner.cpp                      # forced alignment (pocketsphinx)
    align_dataset.cpp                # files and datasets to TextGrids (talkbench align)
  DEPS tb_datasets
  PRIVATE_DEPS tb_pocketsphinx)  # aligner.cpp
target_link_libraries(tb_speech PRIVATE tb_synth ${FLITE_CMULEX_LIB} ${FLITE_LIB})  # g2p.cpp: flite's CMU lexicon, flite_mutex()
target_include_directories(tb_speech PRIVATE ${FLITE_INCLUDE_DIR})                  # g2p.cpp
