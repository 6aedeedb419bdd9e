#include "model/network.h"

#include <algorithm>
#include <cmath>

#include <dlfcn.h>
#include <malloc.h>

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Parallel.h>

#include <fmt/format.h>

#include "core/digest.h"
#include "core/error.h"
#include "model/phones.h"
#include "model/spline.h"

namespace tb::nn {

namespace {

// Mel frames are 256 samples at 16 kHz.
constexpr double kFrameS = 256.0 / 16000.0;

std::shared_ptr<torch::nn::Module> container(torch::nn::Module& parent, const std::string& name) {
  return parent.register_module(name, std::make_shared<torch::nn::Module>());
}

torch::nn::LayerNorm layer_norm(std::int64_t n, double eps) {
  return torch::nn::LayerNorm(torch::nn::LayerNormOptions({n}).eps(eps));
}

// torch::gelu with its backward given a contiguous incoming gradient.
// Debian's libtorch 1.13 computes GELU's backward with oneDNN when the input
// is contiguous float32, into a result allocated in the incoming gradient's
// layout; when that gradient is strided (here: behind the transposes that
// follow the feature encoder's last GELU and the position convolution's),
// oneDNN does not write that result, and what comes back is uninitialised
// memory: 0, 1e19, 1e35 or NaN, different every run (docs/model.md, "The
// GELU fault"; tests/model/network_test.cpp compares with float64).
struct GeluContiguousGrad : torch::autograd::Function<GeluContiguousGrad> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x) {
    ctx->save_for_backward({x});
    return at::gelu(x);
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad) {
    return {at::gelu_backward(grad[0].contiguous(), ctx->get_saved_variables()[0])};
  }
};

torch::Tensor gelu_contiguous_grad(const torch::Tensor& x) {
  if (!x.requires_grad() || !torch::GradMode::is_enabled()) return at::gelu(x);
  return GeluContiguousGrad::apply(x);
}

}  // namespace

torch::Tensor sinusoid_table(std::int64_t n, std::int64_t d) {
  const auto pos = torch::arange(n, torch::kFloat64).unsqueeze(1);
  const auto i = torch::arange(d, torch::kInt64);
  const auto expo = (torch::div(i, 2, "floor") * 2).to(torch::kFloat64) / static_cast<double>(d);
  const auto angle = pos / torch::pow(10000.0, expo).unsqueeze(0);
  auto table = torch::empty({n, d}, torch::kFloat64);
  const auto even = torch::remainder(i, 2).eq(0);
  table = torch::where(even.unsqueeze(0), torch::sin(angle), torch::cos(angle));
  return table.to(torch::kFloat32);
}

torch::Tensor apply_dropout(const torch::Tensor& x, double p, bool training) {
  if (!training || p <= 0.0) return x;
  TB_CHECK(p < 1.0, ConfigError, "dropout: p {} is not in [0, 1)", p);
  if (!x.device().is_cpu()) return torch::dropout(x, p, true);
  auto mask = torch::empty(x.sizes(), torch::kFloat32);
  const auto threshold = static_cast<std::uint64_t>(std::llround(p * 4294967296.0));
  const auto scale = static_cast<float>(1.0 / (1.0 - p));
  const std::int64_t n = mask.numel();
  float* m = mask.data_ptr<float>();
  std::uint64_t state = 0;
  {
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    state = gen.get<at::CPUGeneratorImpl>()->random64();
  }
  // SplitMix64 from that seed: two elements per output.
  auto next = [&state] {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  };
  std::int64_t i = 0;
  for (; i + 1 < n; i += 2) {  // without branches: a random drop mispredicts
    const std::uint64_t r = next();
    m[i] = static_cast<float>((r & 0xffffffffu) >= threshold) * scale;
    m[i + 1] = static_cast<float>((r >> 32) >= threshold) * scale;
  }
  if (i < n) m[i] = static_cast<float>((next() & 0xffffffffu) >= threshold) * scale;
  return x * (x.scalar_type() == torch::kFloat32 ? mask : mask.to(x.scalar_type()));
}

MultiHeadAttentionImpl::MultiHeadAttentionImpl(int hidden, int heads_, double p) : heads(heads_) {
  w_qs = register_module("w_qs", torch::nn::Linear(hidden, hidden));
  w_ks = register_module("w_ks", torch::nn::Linear(hidden, hidden));
  w_vs = register_module("w_vs", torch::nn::Linear(hidden, hidden));
  fc = register_module("fc", torch::nn::Linear(hidden, hidden));
  layer_norm = register_module("layer_norm", nn::layer_norm(hidden, 1e-5));
  dropout = register_module("dropout", torch::nn::Dropout(p));
}

torch::Tensor MultiHeadAttentionImpl::forward(const torch::Tensor& x, const torch::Tensor& pad) {
  const auto b = x.size(0), t = x.size(1), h = x.size(2);
  const auto dk = h / heads;
  auto split = [&](const torch::Tensor& y) { return y.view({b, t, heads, dk}).transpose(1, 2); };  // [B, h, T, dk]
  const auto q = split(w_qs(x)), k = split(w_ks(x)), v = split(w_vs(x));
  // scores = q k^T / sqrt(dk), -inf at padded keys: one product onto the
  // additive mask (a pass over the [B, h, T, T] scores each, not three).
  const auto mask = torch::zeros({b, 1, 1, t}, x.options())
                        .masked_fill(pad.view({b, 1, 1, t}), -std::numeric_limits<float>::infinity())
                        .expand({b, heads, t, t})
                        .reshape({b * heads, t, t});
  const auto scores = torch::baddbmm(mask, q.reshape({b * heads, t, dk}), k.reshape({b * heads, t, dk}).transpose(1, 2),
                                     1.0, 1.0 / std::sqrt(static_cast<double>(dk)));
  const double p = dropout->options.p();
  const auto attn = apply_dropout(torch::softmax(scores, -1), p, is_training());
  const auto out = torch::bmm(attn, v.reshape({b * heads, t, dk})).view({b, heads, t, dk}).transpose(1, 2).reshape({b, t, h});
  return layer_norm(apply_dropout(fc(out), p, is_training()) + x);
}

PositionwiseFeedForwardImpl::PositionwiseFeedForwardImpl(int hidden, int filter, std::array<int, 2> k, double p) {
  w_1 = register_module("w_1", torch::nn::Conv1d(torch::nn::Conv1dOptions(hidden, filter, k[0]).padding((k[0] - 1) / 2)));
  w_2 = register_module("w_2", torch::nn::Conv1d(torch::nn::Conv1dOptions(filter, hidden, k[1]).padding((k[1] - 1) / 2)));
  layer_norm = register_module("layer_norm", nn::layer_norm(hidden, 1e-5));
  dropout = register_module("dropout", torch::nn::Dropout(p));
}

torch::Tensor PositionwiseFeedForwardImpl::forward(const torch::Tensor& x) {
  const auto r = torch::relu(w_1(x.transpose(1, 2)));  // [B, filter, T]
  // A kernel of 1 as the product it is: libtorch's conv1d takes its slow
  // unfolding path for it.
  const auto z = w_2->weight.size(2) == 1
                     ? torch::matmul(w_2->weight.squeeze(2), r) + w_2->bias.view({1, -1, 1})
                     : w_2(r);
  const auto y = z.transpose(1, 2);
  return layer_norm(apply_dropout(y, dropout->options.p(), is_training()) + x);
}

FftBlockImpl::FftBlockImpl(int hidden, int heads, int filter, std::array<int, 2> kernels, double p) {
  slf_attn = register_module("slf_attn", MultiHeadAttention(hidden, heads, p));
  pos_ffn = register_module("pos_ffn", PositionwiseFeedForward(hidden, filter, kernels, p));
}

torch::Tensor FftBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& pad) {
  const auto keep = pad.unsqueeze(-1);
  auto y = slf_attn(x, pad).masked_fill(keep, 0.0);
  return pos_ffn(y).masked_fill(keep, 0.0);
}

FftStackImpl::FftStackImpl(const FftStackConfig& c) : hidden(c.hidden) {
  auto stack = container(*this, "layer_stack");
  for (int i = 0; i < c.layers; ++i) {
    blocks.push_back(stack->register_module(std::to_string(i), FftBlock(c.hidden, c.heads, c.filter, c.kernels, c.dropout)));
  }
}

torch::Tensor FftStackImpl::forward(const torch::Tensor& x, const torch::Tensor& pad) {
  const auto t = x.size(1);
  if (!positions.defined() || positions.size(0) < t) {
    positions = sinusoid_table(std::max<std::int64_t>(t, 1024), hidden).to(x.device());
  }
  auto y = x + positions.slice(0, 0, t).unsqueeze(0);
  for (auto& block : blocks) y = block(y, pad);
  return y;
}

Wav2Vec2Impl::Wav2Vec2Impl(const Wav2Vec2Config& c) : config(c) {
  c.check("Wav2Vec2");
  auto fe = container(*this, "feature_extractor");
  auto conv_layers = container(*fe, "conv_layers");
  std::int64_t in = 1;
  for (std::size_t i = 0; i < c.conv_dim.size(); ++i) {
    auto layer = container(*conv_layers, std::to_string(i));
    convs.push_back(layer->register_module(
        "conv", torch::nn::Conv1d(torch::nn::Conv1dOptions(in, c.conv_dim[i], c.conv_kernel[i])
                                      .stride(c.conv_stride[i])
                                      .bias(c.conv_bias))));
    if (i == 0) {
      group_norm = layer->register_module(
          "layer_norm", torch::nn::GroupNorm(torch::nn::GroupNormOptions(c.conv_dim[0], c.conv_dim[0]).eps(1e-5)));
    }
    in = c.conv_dim[i];
  }
  auto fp = container(*this, "feature_projection");
  projection_norm = fp->register_module("layer_norm", layer_norm(in, c.layer_norm_eps));
  projection = fp->register_module("projection", torch::nn::Linear(in, c.hidden_size));
  auto encoder = container(*this, "encoder");
  auto pos = container(*container(*encoder, "pos_conv_embed"), "conv");
  const std::int64_t h = c.hidden_size, k = c.num_conv_pos_embeddings, g = c.num_conv_pos_embedding_groups;
  // Initialised as torch's Conv1d and weight_norm(dim=2) would be.
  auto v = torch::empty({h, h / g, k});
  torch::nn::init::kaiming_uniform_(v, std::sqrt(5.0));
  pos_weight_v = pos->register_parameter("weight_v", v);
  pos_weight_g = pos->register_parameter("weight_g", at::norm_except_dim(v.detach(), 2, 2).clone());
  const double bound = 1.0 / std::sqrt(static_cast<double>((h / g) * k));
  pos_bias = pos->register_parameter("bias", torch::empty({h}).uniform_(-bound, bound));
  encoder_norm = encoder->register_module("layer_norm", layer_norm(h, c.layer_norm_eps));
  auto layer_list = container(*encoder, "layers");
  for (int i = 0; i < c.num_hidden_layers; ++i) {
    auto l = container(*layer_list, std::to_string(i));
    auto attention = container(*l, "attention");
    Layer layer;
    layer.q = attention->register_module("q_proj", torch::nn::Linear(h, h));
    layer.k = attention->register_module("k_proj", torch::nn::Linear(h, h));
    layer.v = attention->register_module("v_proj", torch::nn::Linear(h, h));
    layer.out = attention->register_module("out_proj", torch::nn::Linear(h, h));
    layer.norm = l->register_module("layer_norm", layer_norm(h, c.layer_norm_eps));
    auto ff = container(*l, "feed_forward");
    layer.inner = ff->register_module("intermediate_dense", torch::nn::Linear(h, c.intermediate_size));
    layer.outer = ff->register_module("output_dense", torch::nn::Linear(c.intermediate_size, h));
    layer.final_norm = l->register_module("final_layer_norm", layer_norm(h, c.layer_norm_eps));
    layers.push_back(layer);
  }
}

torch::Tensor Wav2Vec2Impl::feature_encoder(const torch::Tensor& audio) {
  // The first convolution has one input channel, where libtorch's conv1d
  // is slow (about 10x a matrix product here): it is computed as the product
  // of the strided windows [B, F, K] and the kernels [K, C]. Same sums.
  const auto a = audio.contiguous();
  const std::int64_t k0 = config.conv_kernel[0], s0 = config.conv_stride[0];
  const std::int64_t f0 = (a.size(1) - k0) / s0 + 1;
  const auto windows = a.as_strided({a.size(0), f0, k0}, {a.stride(0), s0, 1});
  auto x = torch::matmul(windows, convs[0]->weight.view({config.conv_dim[0], k0}).t()).transpose(1, 2);  // [B, C, F]
  if (config.conv_bias) x = x + convs[0]->bias.view({1, -1, 1});
  x = gelu_contiguous_grad(group_norm(x));
  for (std::size_t i = 1; i < convs.size(); ++i) {
    TB_CHECK(x.size(2) >= config.conv_kernel[i], ShapeError, "Wav2Vec2: too few frames ({}) for convolution {}",
             x.size(2), i);
    x = gelu_contiguous_grad(convs[i](x));
  }
  return x;
}

torch::Tensor Wav2Vec2Impl::features(const torch::Tensor& audio) {
  std::vector<torch::Tensor> frozen = group_norm->parameters();
  for (const auto& c : convs) {
    for (const auto& p : c->parameters()) frozen.push_back(p);
  }
  const bool trainable = std::any_of(frozen.begin(), frozen.end(), [](const torch::Tensor& p) { return p.requires_grad(); });
  if (trainable || audio.requires_grad()) return feature_encoder(audio);
  Xxh3 stamp;
  for (const auto& p : frozen) {
    const std::int64_t version = p._version();
    const void* data = p.data_ptr();
    stamp.update(&version, sizeof version);
    stamp.update(&data, sizeof data);
  }
  if (stamp.value() != feature_cache_stamp_) {
    feature_cache_.clear();
    feature_cache_bytes_ = 0;
    feature_cache_stamp_ = stamp.value();
  }
  const auto a = audio.contiguous();
  const auto row_bytes = static_cast<std::size_t>(a.size(1) * a.element_size());
  std::vector<torch::Tensor> rows;
  for (std::int64_t i = 0; i < a.size(0); ++i) {
    const auto row = a.slice(0, i, i + 1);
    Xxh3 key;
    const std::int64_t n = a.size(1), dtype = static_cast<std::int64_t>(a.scalar_type());
    key.update(&n, sizeof n);
    key.update(&dtype, sizeof dtype);
    key.update(row.data_ptr(), row_bytes);
    auto it = feature_cache_.find(key.value());
    if (it == feature_cache_.end()) {
      torch::NoGradGuard no_grad;
      auto x = feature_encoder(row);
      feature_cache_bytes_ += x.numel() * x.element_size();
      if (feature_cache_bytes_ > kFeatureCacheBytes) {
        feature_cache_.clear();
        feature_cache_bytes_ = x.numel() * x.element_size();
      }
      it = feature_cache_.emplace(key.value(), x).first;
    }
    rows.push_back(it->second);
  }
  return rows.size() == 1 ? rows[0] : torch::cat(rows);
}

Wav2Vec2Output Wav2Vec2Impl::forward(const torch::Tensor& audio, bool all_states) {
  TB_CHECK(audio.dim() == 2, ShapeError, "Wav2Vec2: audio must be [B, S], not {} dimensions", audio.dim());
  TB_CHECK(audio.size(1) >= config.receptive_field(), ShapeError,
           "Wav2Vec2: {} samples are fewer than the {} its convolutions need for one frame", audio.size(1),
           config.receptive_field());
  return encode(features(audio), {}, all_states);
}

Wav2Vec2Output Wav2Vec2Impl::encode(const torch::Tensor& x, const std::vector<std::int64_t>& frames,
                                    bool all_states) {
  TB_CHECK(x.dim() == 3 && (frames.empty() || static_cast<std::int64_t>(frames.size()) == x.size(0)), ShapeError,
           "Wav2Vec2: features [B, C, F] and {} frame counts do not agree", frames.size());
  Wav2Vec2Output out;
  out.extract_features = projection_norm(x.transpose(1, 2));  // [B, F, C]
  auto hs = projection(out.extract_features);
  const auto b = hs.size(0), t = hs.size(1), h = hs.size(2);
  // Frames past an item's count: zero before the position convolution (as
  // the item alone is padded), and never attended to.
  torch::Tensor key_mask;  // [B heads, T, T]: 0, or -inf at a padded key
  if (std::any_of(frames.begin(), frames.end(), [&](std::int64_t f) { return f != t; })) {
    const auto counts = torch::tensor(frames, torch::kInt64).to(hs.device());
    const auto pad = torch::arange(t, torch::TensorOptions().dtype(torch::kInt64).device(hs.device())).unsqueeze(0) >=
                     counts.unsqueeze(1);  // [B, T]
    hs = hs.masked_fill(pad.unsqueeze(-1), 0.0);
    const std::int64_t heads = config.num_attention_heads;
    key_mask = torch::zeros({b, 1, 1, t}, hs.options())
                   .masked_fill(pad.view({b, 1, 1, t}), -std::numeric_limits<float>::infinity())
                   .expand({b, heads, t, t})
                   .reshape({b * heads, t, t});
  }
  // The position convolution: weight norm over dim 2, same padding, the last
  // frame dropped when the kernel is even, GELU.
  const auto w = at::_weight_norm(pos_weight_v, pos_weight_g, 2);
  const std::int64_t k = config.num_conv_pos_embeddings;
  auto p = torch::conv1d(hs.transpose(1, 2), w, pos_bias, 1, k / 2, 1, config.num_conv_pos_embedding_groups);
  if (k % 2 == 0) p = p.slice(2, 0, p.size(2) - 1);
  hs = encoder_norm(hs + gelu_contiguous_grad(p).transpose(1, 2));
  const std::int64_t heads = config.num_attention_heads, dk = h / heads;
  const double scale = 1.0 / std::sqrt(static_cast<double>(dk));
  if (all_states) out.hidden_states.push_back(hs);
  for (auto& l : layers) {
    auto split = [&](const torch::Tensor& y) { return y.view({b, t, heads, dk}).transpose(1, 2); };
    const auto q = split(l.q(hs) * scale), kk = split(l.k(hs)), v = split(l.v(hs));
    // Onto the additive mask in one product (as MultiHeadAttentionImpl).
    const auto scores = key_mask.defined()
                            ? torch::baddbmm(key_mask, q.reshape({b * heads, t, dk}),
                                             kk.reshape({b * heads, t, dk}).transpose(1, 2))
                                  .view({b, heads, t, t})
                            : torch::matmul(q, kk.transpose(-2, -1));
    const auto attn = torch::softmax(scores, -1);
    const auto a = l.out(torch::matmul(attn, v).transpose(1, 2).reshape({b, t, h}));
    hs = l.norm(hs + a);
    hs = l.final_norm(hs + l.outer(gelu_contiguous_grad(l.inner(hs))));
    if (all_states) out.hidden_states.push_back(hs);
  }
  out.last = hs;
  return out;
}

StyleEncoderImpl::StyleEncoderImpl(const ModelConfig& c) {
  speaker = register_module("speaker", Wav2Vec2(c.speaker));
  emotion = register_module("emotion", Wav2Vec2(c.emotion));
  const int pooled = (c.speaker.hidden_size + c.emotion.hidden_size) / 2;
  proj1 = register_module("proj1", torch::nn::Linear(pooled, c.style_hidden));
  proj2 = register_module("proj2", torch::nn::Linear(c.style_hidden, c.style_dim));
  dropout = register_module("dropout", torch::nn::Dropout(c.style_dropout));
}

namespace {
// Mean over each item's valid frames: x [B, F, H], samples [B].
torch::Tensor pooled(const Wav2Vec2& net, const torch::Tensor& x, const torch::Tensor& samples) {
  const auto b = x.size(0), f = x.size(1);
  std::vector<std::int64_t> valid(b);
  const auto s = samples.to(torch::kCPU);
  for (std::int64_t i = 0; i < b; ++i) {
    valid[i] = std::clamp<std::int64_t>(net->config.frames(s[i].item<std::int64_t>()), 1, f);
  }
  const auto v = torch::tensor(valid, torch::kInt64).to(x.device());
  const auto mask = torch::arange(f, torch::TensorOptions().dtype(torch::kInt64).device(x.device())).unsqueeze(0) <
                    v.unsqueeze(1);
  return (x * mask.unsqueeze(-1).to(x.dtype())).sum(1) / v.unsqueeze(1).to(x.dtype());
}
}  // namespace

torch::Tensor StyleEncoderImpl::forward(const torch::Tensor& audio, const torch::Tensor& samples) {
  TB_CHECK(audio.dim() == 2 && samples.dim() == 1 && samples.size(0) == audio.size(0), ShapeError,
           "the style encoder: audio [B, S] and lengths [B] do not agree");
  const auto lengths = samples.to(torch::kCPU).to(torch::kInt64);
  const std::int64_t width = audio.size(1);
  std::vector<std::int64_t> n(static_cast<std::size_t>(lengths.size(0)));
  bool ragged = false;
  for (std::int64_t i = 0; i < lengths.size(0); ++i) {
    n[i] = lengths[i].item<std::int64_t>();
    TB_CHECK(n[i] >= 1 && n[i] <= width, ShapeError, "the style encoder: item {} has length {}, outside [1, {}]", i,
             n[i], width);
    ragged = ragged || n[i] != width;
  }
  // Wav2Vec2's group norm (in the feature encoder) sees every sample given,
  // so an item shorter than the batch has its features computed alone; the
  // transformer then runs on the batch, its frames past an item's count
  // masked (Wav2Vec2Impl::encode), as each item alone gives it.
  auto last = [&](Wav2Vec2& net) {
    if (!ragged) return net(audio, false).last;
    std::vector<torch::Tensor> feats;
    std::vector<std::int64_t> frames;
    std::int64_t f_max = 0;
    for (std::size_t i = 0; i < n.size(); ++i) {
      TB_CHECK(n[i] >= net->config.receptive_field(), ShapeError,
               "Wav2Vec2: {} samples are fewer than the {} its convolutions need for one frame", n[i],
               net->config.receptive_field());
      feats.push_back(net->features(audio[static_cast<std::int64_t>(i)].slice(0, 0, n[i]).unsqueeze(0)));
      frames.push_back(feats.back().size(2));
      f_max = std::max(f_max, frames.back());
    }
    for (auto& f : feats) {
      if (f.size(2) < f_max) f = torch::constant_pad_nd(f, {0, f_max - f.size(2)});
    }
    return net->encode(torch::cat(feats), frames, false).last;
  };
  const auto a = pooled(speaker, last(speaker), samples);
  const auto e = pooled(emotion, last(emotion), samples);
  auto z = torch::max_pool1d(torch::cat({a, e}, 1).unsqueeze(1), 2, 2).squeeze(1);  // [B, (Ha + He) / 2]
  z = apply_dropout(torch::relu(proj1(z)), dropout->options.p(), is_training());
  return torch::tanh(proj2(z));
}

bool frozen_in_stage_two(const std::string& name) {
  return name.rfind("style.speaker.feature_extractor.", 0) == 0 || name.rfind("style.emotion.feature_extractor.", 0) == 0;
}

void tune_cpu_runtime(int threads) {
  static const bool once = [] {
    mallopt(M_MMAP_THRESHOLD, 1 << 30);  // blocks up to 1 GiB from the heap, reused after free
    mallopt(M_TRIM_THRESHOLD, 1 << 30);  // and not trimmed back below 1 GiB of free memory
    return true;
  }();
  (void)once;
  at::set_num_threads(threads);
  // Debian's libtorch calls OpenBLAS, which has its own pool.
  using SetThreads = void (*)(int);
  if (auto* f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) f(threads);
}

torch::Tensor length_regulate(const torch::Tensor& x, const torch::Tensor& durations) {
  TB_CHECK(x.dim() == 3 && durations.dim() == 2 && x.size(0) == durations.size(0) && x.size(1) == durations.size(1),
           ShapeError, "length regulation: phones [B, P, H] and durations [B, P] do not agree");
  const auto b = x.size(0);
  const auto d = durations.to(torch::kCPU).to(torch::kInt64).contiguous();
  TB_CHECK(d.numel() == 0 || d.min().item<std::int64_t>() >= 0, ShapeError,
           "length regulation: a duration is negative");
  const auto sums = d.sum(1);
  const std::int64_t t = b == 0 ? 0 : sums.max().item<std::int64_t>();
  // Each frame's phone index; frames past an item's sum gather row 0 and are zeroed.
  auto index = torch::zeros({b, t}, torch::kInt64);
  auto valid = torch::zeros({b, t}, torch::kBool);
  const auto* dp = d.data_ptr<std::int64_t>();
  auto* ip = index.data_ptr<std::int64_t>();
  auto* vp = valid.data_ptr<bool>();
  const auto p = d.size(1);
  for (std::int64_t i = 0; i < b; ++i) {
    std::int64_t f = 0;
    for (std::int64_t j = 0; j < p; ++j) {
      for (std::int64_t r = 0; r < dp[i * p + j]; ++r, ++f) {
        ip[i * t + f] = j;
        vp[i * t + f] = true;
      }
    }
  }
  const auto idx = index.to(x.device()).unsqueeze(-1).expand({b, t, x.size(2)});
  return torch::gather(x, 1, idx) * valid.to(x.device()).unsqueeze(-1).to(x.dtype());
}

NetworkImpl::NetworkImpl(const ModelConfig& c) : config(c) {
  c.check("model configuration");
  encoder = register_module("encoder", FftStack(c.encoder));
  src_word_emb = encoder->register_module(
      "src_word_emb",
      torch::nn::Embedding(torch::nn::EmbeddingOptions(phone_vocabulary_size(), c.encoder.hidden).padding_idx(0)));
  decoder = register_module("decoder", FftStack(c.decoder));
  style = register_module("style", StyleEncoder(c));
  mel_linear = register_module("mel_linear", torch::nn::Linear(c.decoder.hidden, c.mel_bins));
  auto head = container(*this, "vertex_head");
  vertex_hidden = head->register_module("hidden", torch::nn::Linear(c.decoder.hidden, c.vertex_hidden));
  vertex_out = head->register_module("out", torch::nn::Linear(c.vertex_hidden, 3 * static_cast<std::int64_t>(c.vertices)));
}

DecodeOutput NetworkImpl::decode(const torch::Tensor& phone_ids, const torch::Tensor& durations,
                                 const torch::Tensor& style_vec) {
  TB_CHECK(phone_ids.dim() == 2 && durations.sizes() == phone_ids.sizes(), ShapeError,
           "the network: phone ids [B, P] and durations [B, P] do not agree");
  TB_CHECK(style_vec.dim() == 2 && style_vec.size(0) == phone_ids.size(0) && style_vec.size(1) == config.style_dim,
           ShapeError, "the network: the style must be [B, {}]", config.style_dim);
  const auto phone_pad = phone_ids.eq(0);
  const auto enc = encoder(src_word_emb(phone_ids), phone_pad);
  DecodeOutput out;
  out.frames = durations.to(torch::kInt64).sum(1);
  auto x = length_regulate(enc, durations);
  const auto t = x.size(1);
  out.pad = torch::arange(t, torch::TensorOptions().dtype(torch::kInt64).device(x.device())).unsqueeze(0) >=
            out.frames.to(x.device()).unsqueeze(1);
  x = (x + style_vec.unsqueeze(1)).masked_fill(out.pad.unsqueeze(-1), 0.0);
  out.hidden = decoder(x, out.pad);
  return out;
}

torch::Tensor NetworkImpl::mel(const DecodeOutput& d) { return mel_linear(d.hidden).masked_fill(d.pad.unsqueeze(-1), 0.0); }

torch::Tensor NetworkImpl::spline(std::int64_t t_frames, std::int64_t out_frames) {
  const auto key = std::make_pair(t_frames, out_frames);
  if (const auto it = spline_cache.find(key); it != spline_cache.end()) return it->second;
  std::vector<float> m = spline_resample_matrix(t_frames, kFrameS, out_frames, 1.0 / config.fps);
  auto tensor = torch::from_blob(m.data(), {out_frames, t_frames}, torch::kFloat32).clone();
  if (spline_cache.size() > 64) spline_cache.clear();
  spline_cache.emplace(key, tensor);
  return tensor;
}

torch::Tensor NetworkImpl::resampled(const DecodeOutput& d, const std::vector<std::int64_t>& out_frames) {
  const auto b = d.hidden.size(0);
  TB_CHECK(static_cast<std::int64_t>(out_frames.size()) == b, ShapeError,
           "the network: {} output lengths for a batch of {}", out_frames.size(), b);
  const auto h = torch::tanh(vertex_hidden(d.hidden));  // [B, T, D]
  const auto frames = d.frames.to(torch::kCPU);
  const std::int64_t f_max = b == 0 ? 0 : *std::max_element(out_frames.begin(), out_frames.end());
  std::vector<torch::Tensor> items;
  for (std::int64_t i = 0; i < b; ++i) {
    const std::int64_t t = frames[i].item<std::int64_t>();
    const auto m = spline(t, out_frames[i]).to(h.device());
    auto r = torch::matmul(m, h[i].slice(0, 0, t));  // [F_i, D]
    items.push_back(out_frames[i] == f_max ? r : torch::constant_pad_nd(r, {0, 0, 0, f_max - out_frames[i]}));
  }
  return b == 1 ? items[0].unsqueeze(0) : torch::stack(items);  // [B, F, D]
}

torch::Tensor NetworkImpl::vertices(const DecodeOutput& d, const std::vector<std::int64_t>& out_frames) {
  auto v = vertex_out(resampled(d, out_frames));
  const std::int64_t f_max = v.size(1);
  if (std::all_of(out_frames.begin(), out_frames.end(), [&](std::int64_t f) { return f == f_max; })) return v;
  std::vector<std::int64_t> of(out_frames);
  const auto lengths = torch::tensor(of, torch::kInt64).to(v.device());
  const auto pad = torch::arange(f_max, torch::TensorOptions().dtype(torch::kInt64).device(v.device())).unsqueeze(0) >=
                   lengths.unsqueeze(1);
  return v.masked_fill(pad.unsqueeze(-1), 0.0);
}

}  // namespace tb::nn
