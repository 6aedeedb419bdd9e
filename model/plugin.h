#pragma once
// The model layer's plugin interface. The reference model (DESIGN.md section
// 7) lives in libtb_model.so, the only library that links libtorch; the
// talkbench binary opens it with dlopen only for the commands that need it,
// so every other command starts without libtorch's 0.6-1.0 s of static
// initialisers.
//
// The boundary is a C ABI: plain structs and functions, no C++ types and no
// exceptions cross it. A function that can fail returns 0 on success, 1 on a
// user error (a bad file, a mismatching checkpoint: one line in `err`), 2 on an
// internal error; `err` holds at most `err_size` bytes, NUL terminated.
// Arrays come back through a sink callback, valid only during the call.
//
// Example (model/model_loader.h does this):
//   void* h = dlopen("libtb_model.so", RTLD_NOW | RTLD_LOCAL);
//   auto get = (const TbModelPlugin* (*)())dlsym(h, "tb_model_plugin");
//   get()->abi_version == TB_MODEL_ABI_VERSION

#include <cstddef>
#include <cstdint>

#define TB_MODEL_ABI_VERSION 4

extern "C" {

// A float32 C-order array handed out by the plugin.
struct TbArray {
  const char* name;        // "vertices", "style", "hidden_state_03", ...
  const float* data;
  const std::int64_t* shape;
  int ndim;
};
typedef void (*TbArraySink)(void* context, const TbArray* array);

// One item to run: the driving content and the style's reference audio.
struct TbInferRequest {
  const std::int64_t* phone_ids;  // [n_phones], model/phones.h ids
  const std::int64_t* durations;  // [n_phones], 16 ms frames each (sum: the driving audio's Mel frames)
  std::int64_t n_phones;
  const float* style_audio;       // [n_style] 16 kHz mono, peak 1 (speech/audio.h)
  std::int64_t n_style;
  std::int64_t out_frames;        // frames at the config's fps to produce (model/spline.h resampled_frames)
};

// Text handed out by the plugin (a JSON document), valid only during the call.
typedef void (*TbTextSink)(void* context, const char* text);
// One training item (model/training.h TrainItem), borrowed for the call.
struct TbTrainItem {
  const char* id;
  const char* subject;
  const std::int64_t* phone_ids;  // [n_phones]
  const std::int64_t* durations;  // [n_phones] 16 ms frames (sum: the item's Mel frames)
  std::int64_t n_phones;
  const float* style_audio;       // [n_style] 16 kHz mono, peak 1 (the item's own audio)
  std::int64_t n_style;
  const float* target;            // Stage I: log-Mel [frames, mel_bins]; Stage II: vertices [frames, 3 V], scaled
  std::int64_t target_frames;
  int validation;                 // 1: the split's validation part
  const float* template_v3;       // Stage II: the subject's neutral template [n_template = 3 V], scaled; or null
  std::int64_t n_template;
};
struct TbTrainData {
  const TbTrainItem* items;
  std::int64_t n_items;
  double fps;                             // Stage II: the vertices' frame rate
  std::int64_t vertices;                  // Stage II: V
  const float* vertex_weights;            // [V] the weighting mask
  const std::int32_t* landmark_vertices;  // [n_landmarks, 3]
  const float* landmark_bary;             // [n_landmarks, 3]
  std::int64_t n_landmarks;
  const std::int32_t* lap_rows;           // the V x V mesh Laplacian, COO [lap_nnz]
  const std::int32_t* lap_cols;
  const float* lap_values;
  std::int64_t lap_nnz;
  const char* digest;                     // of all of the above (the request's identity)
};
struct TbTrainEvents {
  void* context;
  TbTextSink on_event;                    // a JSON object per step and per validation pass
  int (*should_stop)(void* context);      // non-zero: stop at the next step (a resume point is written)
};
struct TbModelPlugin {
  int abi_version;             // TB_MODEL_ABI_VERSION of the plugin's build
  const char* torch_version;   // e.g. "1.13.1"
  // Runs a small matrix product on the CPU and writes a one-line result (with
  // the thread count) into buf; returns 0 on success, 1 on failure.
  int (*self_test)(char* buf, std::size_t size);

  // Sets libtorch's intra-op threads (1 to 64).
  void (*set_threads)(int threads);

  // Writes an untrained checkpoint: `config_json` (model/config.h schema),
  // parameters initialised from `seed`; the style encoder's two networks
  // loaded from Hugging Face Wav2Vec2 weights files when the paths are non-empty
  // (model.safetensors or pytorch_model.bin; the classifier heads are ignored).
  // `provenance_json` is stored in the checkpoint's metadata. On success
  // `report` holds a JSON object: {"parameters": N, "speaker": {...}, "emotion": {...}}
  // (each: the file, its digest, the tensors used and the unused ones).
  int (*create_checkpoint)(const char* config_json, std::uint64_t seed, const char* speaker_weights,
                           const char* emotion_weights, const char* out_path, const char* provenance_json,
                           char* report, std::size_t report_size, char* err, std::size_t err_size);

  // Opens a checkpoint; *model receives a handle for infer/close. `info`
  // receives a JSON object {"config": ..., "metadata": {...}, "parameters": N}.
  int (*open_checkpoint)(const char* path, void** model, char* info, std::size_t info_size, char* err,
                         std::size_t err_size);
  // Runs one item (eval mode, no gradients) and hands out "vertices"
  // [out_frames, 3 N_v] and "style" [style_dim] (also "mel" [T, mel_bins]
  // when want_mel is non-zero).
  int (*infer)(void* model, const TbInferRequest* request, int want_mel, TbArraySink sink, void* context, char* err,
               std::size_t err_size);
  void (*close_model)(void* model);

  // Runs a Hugging Face Wav2Vec2 weights file on audio (16 kHz mono):
  // "extract_features" [F, C] and "hidden_state_00" .. "hidden_state_NN"
  // [F, H]. `config_json` is a Hugging Face config.json's text (or "" for
  // Wav2Vec2 base). `report` as for create_checkpoint's networks.
  int (*run_wav2vec2)(const char* weights, const char* config_json, const float* audio, std::int64_t n_audio,
                      TbArraySink sink, void* context, char* report, std::size_t report_size, char* err,
                      std::size_t err_size);

  // A user's TorchScript model (docs/model.md): forward(audio: Tensor[S],
  // phone_ids: Optional[Tensor], durations: Optional[Tensor]) -> Tensor[T, 3 N_v].
  // open checks the signature; run hands out "vertices".
  int (*open_torchscript)(const char* path, void** module, char* info, std::size_t info_size, char* err,
                          std::size_t err_size);
  int (*run_torchscript)(void* module, const float* audio, std::int64_t n_audio, const std::int64_t* phone_ids,
                         const std::int64_t* durations, std::int64_t n_phones, TbArraySink sink, void* context,
                         char* err, std::size_t err_size);
  void (*close_torchscript)(void* module);
  // Trains (or resumes) the network (model/training.h). request_json:
  // {"options": TrainOptions JSON, "config": ModelConfig JSON, "init": a Stage I
  // checkpoint or "", "out_dir": DIR, "provenance": {...}, and for
  // data-parallel training "distributed": {"rank", "world_size", "rendezvous":
  // "file://PATH" | "tcp://HOST:PORT", "timeout_s"} (model/distributed.h; this
  // process is one rank, only rank 0 writes out_dir)}. The summary JSON goes
  // to `summary`.
  int (*train)(const char* request_json, const TbTrainData* data, const TbTrainEvents* events, TbTextSink summary,
               void* summary_context, char* err, std::size_t err_size);
  // The style vector [style_dim] of each audio (eval mode): "style" per call.
  int (*style_vector)(void* model, const float* audio, std::int64_t n_audio, TbArraySink sink, void* context,
                      char* err, std::size_t err_size);
};

// Exported by libtb_model.so (the library is built with hidden visibility).
__attribute__((visibility("default"))) const TbModelPlugin* tb_model_plugin();

}  // extern "C"
