find_package(benchmark REQUIRED)
# tb_add_bench(NAME SRCS ... DEPS ...): a Google Benchmark program (not a test).
function(tb_add_bench name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SRCS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  tb_target_flags(${name})
endfunction()
tb_add_bench(metrics_bench SRCS metrics_bench.cpp DEPS tb_metrics Threads::Threads)
target_compile_options(metrics_bench PRIVATE -O3)
# The scene is the render tests' synthetic head (tests/render, with the tests).
if(TARGET tb_render_test_support)
  tb_add_bench(render_bench SRCS render_bench.cpp DEPS tb_render tb_render_test_support)  # run under xvfb-run -a
endif()
tb_add_bench(mel_bench SRCS mel_bench.cpp DEPS tb_speech)
# The reference model's inference (libtorch): small and paper configurations.
if(TARGET tb_model_impl)
  tb_add_bench(model_bench SRCS model_bench.cpp DEPS tb_model_impl tb_synth)  # tb_synth: a BIWI-size head for the Laplacian losses
endif()
