#pragma once
// The reference network in libtorch (DESIGN.md section 7; the paper's
// tab:moduleparams). Internal to libtb_model.so: this header includes
// libtorch, so only the model's own sources and its tests include it.
//
// Parameter names (the checkpoints' tensor names):
//   encoder.src_word_emb.weight                      [vocabulary, hidden]  (row 0: padding, kept zero)
//   encoder.layer_stack.{i}.slf_attn.{w_qs,w_ks,w_vs,fc}.{weight,bias}
//   encoder.layer_stack.{i}.slf_attn.layer_norm.{weight,bias}
//   encoder.layer_stack.{i}.pos_ffn.{w_1,w_2}.{weight,bias}, .pos_ffn.layer_norm.{weight,bias}
//   decoder.layer_stack.{i}....                      (the same)
//   style.speaker.<Hugging Face Wav2Vec2Model name>, style.emotion.<...>
//   style.proj1.{weight,bias}, style.proj2.{weight,bias}
//   mel_linear.{weight,bias}                         F_s1
//   vertex_head.hidden.{weight,bias}, vertex_head.out.{weight,bias}   F_s2 (out.weight is W, 3 N_v x D)
// as FastSpeech2 (ming024) and Hugging Face's transformers name them.
//
// Shapes: B items, P phones, T 16 ms frames, F output frames at the
// dataset's fps, S audio samples at 16 kHz, H the width.

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "model/config.h"

namespace tb::nn {

// FastSpeech2's sinusoid table: [n, d], row p, column i:
//   angle = p / 10000^(2 floor(i / 2) / d); sin(angle) for even i, cos for odd i.
torch::Tensor sinusoid_table(std::int64_t n, std::int64_t d);

// Inverted dropout as torch::dropout computes it, x * m / (1 - p) with
// independent m_i ~ Bernoulli(1 - p), in training mode (x itself otherwise,
// or when p is 0). The mask: 32 bits per element (dropped when below
// p 2^32) of a SplitMix64 stream seeded by one 64-bit draw of the default CPU
// generator, so manual_seed and the generator's saved state determine it:
// libtorch 1.13's bernoulli_ (Debian's, without MKL) takes about 10 ns an
// element, this under 1. The modules' dropouts (the attention weights'
// [B, heads, T, T] most) use it.
torch::Tensor apply_dropout(const torch::Tensor& x, double p, bool training);

// Multi-head self-attention with a residual and a layer norm after it:
//   out = layer_norm(fc(softmax(q k^T / sqrt(d_k), padded keys -inf) v) + x)
struct MultiHeadAttentionImpl : torch::nn::Module {
  MultiHeadAttentionImpl(int hidden, int heads, double dropout);
  // x [B, T, H]; pad [B, T] bool, true at padding. Returns [B, T, H].
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& pad);
  int heads;
  torch::nn::Linear w_qs{nullptr}, w_ks{nullptr}, w_vs{nullptr}, fc{nullptr};
  torch::nn::LayerNorm layer_norm{nullptr};
  torch::nn::Dropout dropout{nullptr};
};
TORCH_MODULE(MultiHeadAttention);

// y = layer_norm(w_2(relu(w_1(x))) + x), the convolutions over time.
struct PositionwiseFeedForwardImpl : torch::nn::Module {
  PositionwiseFeedForwardImpl(int hidden, int filter, std::array<int, 2> kernels, double dropout);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Conv1d w_1{nullptr}, w_2{nullptr};
  torch::nn::LayerNorm layer_norm{nullptr};
  torch::nn::Dropout dropout{nullptr};
};
TORCH_MODULE(PositionwiseFeedForward);

// One FFT block: attention, then the feed-forward; padded positions are set
// to zero after each.
struct FftBlockImpl : torch::nn::Module {
  FftBlockImpl(int hidden, int heads, int filter, std::array<int, 2> kernels, double dropout);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& pad);
  MultiHeadAttention slf_attn{nullptr};
  PositionwiseFeedForward pos_ffn{nullptr};
};
TORCH_MODULE(FftBlock);

// x + positions, then the blocks.
struct FftStackImpl : torch::nn::Module {
  explicit FftStackImpl(const FftStackConfig& c);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& pad);
  std::vector<FftBlock> blocks;  // registered as layer_stack.{i}
  std::int64_t hidden;
  torch::Tensor positions;  // a cache of sinusoid_table rows (not a parameter)
};
TORCH_MODULE(FftStack);

// Wav2Vec2 with Hugging Face's module names (group-norm feature extractor,
// post-norm transformer layers: the base models), as Hugging Face's
// Wav2Vec2Model computes it in eval mode; its dropouts are not applied (also
// not in training: the style encoder is fine-tuned without them). No
// attention mask in forward, as for the base models; the style encoder
// computes the features of an item shorter than its batch's width alone and
// masks its padded frames in the transformer (encode), since padding would
// change its style.
struct Wav2Vec2Output {
  torch::Tensor extract_features;             // [B, F, conv_dim.back()] after feature_projection.layer_norm
  std::vector<torch::Tensor> hidden_states;   // [B, F, H] each: the layers' input, then every layer's output
  torch::Tensor last;                         // hidden_states.back()
};
struct Wav2Vec2Impl : torch::nn::Module {
  explicit Wav2Vec2Impl(const Wav2Vec2Config& c);
  // audio [B, S] float32. all_states: keep every hidden state (else only last).
  Wav2Vec2Output forward(const torch::Tensor& audio, bool all_states);
  // The convolutional feature encoder (feature_extractor.*): [B, C, F]
  // after the last convolution's GELU. While none of its parameters
  // requires a gradient (Stage II freezes them: frozen_in_stage_two), the
  // result of each clip (row of `audio`) is kept, by the digest of its
  // samples, and given again for the same samples: Stage II computes each
  // utterance's convolutions once, not once per epoch. The kept results are
  // dropped when a parameter changes (its version counter or storage) and
  // when they pass kFeatureCacheBytes.
  torch::Tensor features(const torch::Tensor& audio);
  // The rest of forward from features x [B, C, F]: item b has frames[b]
  // valid frames (empty: all F), the others zero before the position
  // convolution and masked as attention keys, so each item's valid frames
  // are as the item alone gives them (up to rounding).
  Wav2Vec2Output encode(const torch::Tensor& x, const std::vector<std::int64_t>& frames, bool all_states);
  static constexpr std::int64_t kFeatureCacheBytes = std::int64_t{512} << 20;
  Wav2Vec2Config config;
  std::vector<torch::nn::Conv1d> convs;
  torch::nn::GroupNorm group_norm{nullptr};
  torch::nn::LayerNorm projection_norm{nullptr};
  torch::nn::Linear projection{nullptr};
  torch::Tensor pos_weight_g, pos_weight_v, pos_bias;
  torch::nn::LayerNorm encoder_norm{nullptr};
  struct Layer {
    torch::nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, out{nullptr};
    torch::nn::LayerNorm norm{nullptr}, final_norm{nullptr};
    torch::nn::Linear inner{nullptr}, outer{nullptr};
  };
  std::vector<Layer> layers;

 private:
  torch::Tensor feature_encoder(const torch::Tensor& audio);
  std::map<std::uint64_t, torch::Tensor> feature_cache_;  // by the clip's digest: [1, C, F]
  std::uint64_t feature_cache_stamp_ = 0;                 // the parameters' versions and storages it was made with
  std::int64_t feature_cache_bytes_ = 0;
};
TORCH_MODULE(Wav2Vec2);

// Stage II's rule (as Hugging Face's freeze_feature_encoder): the two
// Wav2Vec2 networks' convolutional feature encoders,
// style.{speaker,emotion}.feature_extractor.* (the seven convolutions and
// the first one's group norm), are not trained in Stage II; their
// feature_projection, position convolution and transformer layers are.
// They come from Stage I or from pretrained Hugging Face weights (a Stage II
// run from scratch keeps them at the seed's initialisation). True for those
// parameter names. With them frozen, Wav2Vec2Impl::features computes each
// utterance's convolutions once per run.
bool frozen_in_stage_two(const std::string& name);

// The style encoder: both networks' last hidden states averaged over their
// valid frames, concatenated, MaxPool1d(2, 2) over the features,
// Linear(style_hidden) + ReLU + Dropout, Linear(style_dim) + Tanh.
struct StyleEncoderImpl : torch::nn::Module {
  explicit StyleEncoderImpl(const ModelConfig& c);
  // audio [B, S] (zero padded), samples [B] int64 (each item's length, in
  // [1, S]). Returns [B, style_dim], each row as the item alone gives it.
  torch::Tensor forward(const torch::Tensor& audio, const torch::Tensor& samples);
  Wav2Vec2 speaker{nullptr}, emotion{nullptr};
  torch::nn::Linear proj1{nullptr}, proj2{nullptr};
  torch::nn::Dropout dropout{nullptr};
};
TORCH_MODULE(StyleEncoder);

struct DecodeOutput {
  torch::Tensor hidden;  // [B, T, H] the decoder's top layer
  torch::Tensor pad;     // [B, T] bool, true past each item's frames
  torch::Tensor frames;  // [B] int64, each item's frame count (the durations' sum)
};

struct NetworkImpl : torch::nn::Module {
  explicit NetworkImpl(const ModelConfig& c);
  // Phone ids [B, P] int64 (0 = padding), durations [B, P] int64 (frames;
  // 0 at padding), style [B, style_dim]: encoder, length regulation, plus the
  // style on every frame, decoder.
  DecodeOutput decode(const torch::Tensor& phone_ids, const torch::Tensor& durations, const torch::Tensor& style);
  // F_s1: [B, T, mel_bins].
  torch::Tensor mel(const DecodeOutput& d);
  // F_s2 with the spline resampling to `out_frames[b]` frames at the fps:
  // Linear + Tanh at the 16 ms frames, the spline operator (model/spline.h),
  // then the last Linear, which commutes with it (the operator's rows sum to
  // one, so the bias passes unchanged): [B, max F, 3 N_v], zero past each
  // item's frames.
  torch::Tensor vertices(const DecodeOutput& d, const std::vector<std::int64_t>& out_frames);
  // F_s2 before its last Linear, the input of Stage II's loss
  // (model/losses.h stage_two_loss): Linear + Tanh and the spline operator,
  // [B, max F, vertex_hidden], zero past each item's frames.
  torch::Tensor resampled(const DecodeOutput& d, const std::vector<std::int64_t>& out_frames);
  // The spline operator [F, T] for T frames (cached).
  torch::Tensor spline(std::int64_t t_frames, std::int64_t out_frames);

  ModelConfig config;
  torch::nn::Embedding src_word_emb{nullptr};
  FftStack encoder{nullptr}, decoder{nullptr};
  StyleEncoder style{nullptr};
  torch::nn::Linear mel_linear{nullptr}, vertex_hidden{nullptr}, vertex_out{nullptr};
  std::map<std::pair<std::int64_t, std::int64_t>, torch::Tensor> spline_cache;
};
TORCH_MODULE(Network);

// Makes glibc keep the large blocks libtorch frees for reuse instead of
// returning them to the kernel: every output of a few MB would otherwise be a
// fresh mmap whose pages the kernel zeroes on first touch (measured: 60 of
// the 70 ms of the small configuration's decoder for 5 s on this VM). Also
// sets OpenBLAS's own thread count to libtorch's (its idle threads otherwise
// spin in sched_yield beside libtorch's). Called by the plugin when loaded
// and by set_threads; idempotent.
void tune_cpu_runtime(int threads);

// Expands encoder outputs [B, P, H] by durations [B, P] into [B, T, H]
// (T = the largest sum; zero past each item's sum). Gradients flow to x.
torch::Tensor length_regulate(const torch::Tensor& x, const torch::Tensor& durations);

}  // namespace tb::nn
