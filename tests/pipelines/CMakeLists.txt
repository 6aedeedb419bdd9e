tb_add_test(pipelines_tests
  SRCS
    ablation_analysis_test.cpp    # ablate's analysis on hand values: verdicts, the still-template check, curves, Laplacian energy
  DEPS tb_pipelines)
