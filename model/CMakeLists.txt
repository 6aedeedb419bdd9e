# The reference model (DESIGN.md section 7).
#
# tb_model_core: the parts that need no libtorch (the configuration schema, the
# phone vocabulary, the spline resampling operator, phone tracks and content
# edits). The runners link it; so does the plugin.
tb_add_library(tb_model_core
  SRCS
    config.cpp           # ModelConfig: the paper and small configurations, checked
    phones.cpp           # the phone vocabulary (ARPABET with stress, silence, padding)
    spline.cpp           # natural cubic spline resampling as a fixed linear operator
    content.cpp          # alignments to phone ids and frame durations; word replacement and muting
    training_plan.cpp    # training options, the learning-rate schedule, length-bucketed batch order
  DEPS tb_speech nlohmann_json::nlohmann_json
  PRIVATE_DEPS tb_metrics ${FLITE_USENGLISH_LIB} ${FLITE_LIB})  # content.cpp: flite's per-phone durations (us_dur_stats)
target_include_directories(tb_model_core PRIVATE ${FLITE_INCLUDE_DIR})

# tb_model_client: the plugin's C ABI as C++ (sessions, training calls, one
# item's inputs), opened with dlopen; no libtorch. The pipelines call it.
tb_add_library(tb_model_client
  SRCS
    model_loader.cpp     # libtb_model.so, found and opened once
    model_run.cpp        # ModelSession, TrainingSession; an item's inputs; --template files
  DEPS tb_core tb_model_core tb_formats tb_datasets tb_speech)

# tb_model: the network in libtorch, a shared plugin that talkbench opens with
# dlopen on demand (model/model_loader.h). The only library that links libtorch.
if(TB_BUILD_MODEL)
  # libgloo: libtorch's c10d Gloo headers (ProcessGroupGloo.hpp) derive from
  # and inline Gloo's classes; libtorch_cpu.so links the same shared library.
  find_library(TB_GLOO_LIBRARY NAMES gloo REQUIRED)
  # The network and its files, static so that the model tests reach its C++;
  # the plugin (a shared library with hidden symbols) exports only the C ABI.
  tb_add_library(tb_model_impl
    SRCS
      network.cpp        # the network: FFT blocks, Wav2Vec2, style encoder, heads
      checkpoint.cpp     # checkpoints; Hugging Face Wav2Vec2 weights
      torchscript.cpp    # a user's TorchScript model (torch/script.h only here)
      losses.cpp         # Stage II: weighted vertex MAE, temporal MAE, Lap-Mod, Tikhonov
      mae_kernels.cpp    # the fused MAE pass's inner loops (no libtorch, -O3)
      adam.cpp           # Adam with bias correction, the gradients' global norm
      train_state.cpp    # the resume point: parameters, Adam's moments, the state's JSON
      training.cpp       # Stage I and Stage II training: the loop, validation, best checkpoint, resume
      distributed.cpp    # data-parallel training: one rank of a c10d Gloo process group
    DEPS tb_core tb_model_core tb_formats ${TORCH_LIBRARIES} ${TB_GLOO_LIBRARY})
  target_include_directories(tb_model_impl SYSTEM PUBLIC ${TORCH_INCLUDE_DIRS})
  set_target_properties(tb_model_impl PROPERTIES CXX_VISIBILITY_PRESET hidden)
  # <torch/torch.h> costs about 18 s per translation unit: parse it once.
  target_precompile_headers(tb_model_impl PRIVATE <torch/torch.h>)
  # Two batches of libtorch files, compiled side by side on two cores.
  set_target_properties(tb_model_impl PROPERTIES UNITY_BUILD_BATCH_SIZE 4)
  # The fused loss's loops over [frames x 3 N_v] are vectorised at -O3 only,
  # and the precompiled header would impose its -O2 on a file that uses it.
  set_source_files_properties(mae_kernels.cpp PROPERTIES COMPILE_OPTIONS "-O3" SKIP_PRECOMPILE_HEADERS ON)

  tb_add_library(tb_model SHARED
    SRCS plugin.cpp      # the C ABI (model/plugin.h)
    DEPS tb_core
    PRIVATE_DEPS tb_model_impl)
  set_target_properties(tb_model PROPERTIES CXX_VISIBILITY_PRESET hidden)
  target_precompile_headers(tb_model REUSE_FROM tb_model_impl)
endif()
