tb_add_test(evaluation_tests
  SRCS
    run_dir_test.cpp
  DEPS tb_evaluation)
