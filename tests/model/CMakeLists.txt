# tb_model_core (no libtorch): configuration, phones, spline, content edits.
tb_add_test(model_core_tests
  SRCS
    config_test.cpp
    phones_test.cpp
    spline_test.cpp
    content_test.cpp
    training_plan_test.cpp
    fixture_weights_test.cpp
    fixture_weights.cpp
  DEPS tb_model_core tb_metrics)  # tb_metrics: closure events of edited alignments

# The only test binary that links libtorch: the network, checkpoints and the plugin.
if(TB_BUILD_MODEL)
  tb_add_test(model_tests
    SRCS
      plugin_test.cpp
      network_test.cpp     # shapes, masks, length regulation, determinism, checkpoints
      parity_test.cpp      # Wav2Vec2 base and an FFT block against PyTorch (tests/fixtures/model)
      losses_test.cpp      # Stage II loss terms, Lap-Mod against the per-frame Laplacian
      training_test.cpp    # Stage I / II training: losses fall, frozen parts, resume bit for bit; Adam; the resume point
      fixture_weights.cpp
    DEPS tb_model tb_model_impl)
  target_precompile_headers(model_tests PRIVATE <torch/torch.h>)  # its own: an executable is -fPIE
endif()
