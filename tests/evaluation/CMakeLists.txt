tb_add_test(evaluation_tests
  SRCS
    run_dir_test.cpp
    layouts_test.cpp  # every synth layout through score and the report
    faults_test.cpp   # bad inputs and faults (docs/faults.md)
  DEPS tb_evaluation tb_reports tb_synth)
