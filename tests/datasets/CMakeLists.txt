tb_add_test(datasets_tests
  SRCS
    corpus_writers.cpp
    dataset_test.cpp
    vocaset_test.cpp
    biwi_test.cpp
    esd_ljspeech_test.cpp
    split_test.cpp
    toy_layout_test.cpp  # a layout added by one row (register_layout)
    input_files_test.cpp  # FIFOs inside dataset folders
    family_test.cpp
  DEPS tb_datasets)
