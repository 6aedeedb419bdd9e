tb_add_test(evaluation_tests
  SRCS
    run_dir_test.cpp
    layouts_test.cpp  # every synth layout through score and the report
    faults_test.cpp   # bad inputs and faults (docs/faults.md)
    align_auto_test.cpp  # score --align auto
  DEPS tb_evaluation tb_reports tb_synth)
