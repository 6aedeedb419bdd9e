tb_add_library(tb_baselines
  SRCS
    adapter.cpp
  DEPS tb_datasets)
