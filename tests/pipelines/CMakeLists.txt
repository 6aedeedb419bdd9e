tb_add_test(pipelines_tests
  SRCS
    ablation_analysis_test.cpp    # ablate's analysis on hand values: verdicts, the still-template check, curves, Laplacian energy
    options_test.cpp              # the pipelines' options: check() names each bad field
  DEPS tb_pipelines)
