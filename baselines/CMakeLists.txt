tb_add_library(tb_baselines
  SRCS
    adapter.cpp
    still.cpp    # the still template, the "doing nothing" reference
  DEPS tb_datasets)
