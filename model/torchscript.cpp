#include "model/torchscript.h"

#include <sstream>

#include <fmt/format.h>
#include <torch/script.h>

#include "core/error.h"
#include "core/input_file.h"

namespace tb {

namespace {

constexpr const char* kSignature =
    "forward(self, audio: Tensor, phone_ids: Optional[Tensor], durations: Optional[Tensor]) -> Tensor";

std::string script_shape_text(const torch::Tensor& t) {
  std::string s = "[";
  for (std::int64_t i = 0; i < t.dim(); ++i) s += (i ? ", " : "") + std::to_string(t.size(i));
  return s + "]";
}

bool is_tensor(const c10::TypePtr& t) { return t->kind() == c10::TypeKind::TensorType; }
bool is_optional_tensor(const c10::TypePtr& t) {
  if (t->kind() != c10::TypeKind::OptionalType) return false;
  return is_tensor(t->expectRef<c10::OptionalType>().getElementType());
}

class Impl : public TorchScriptModel {
 public:
  Impl(std::filesystem::path path, torch::jit::script::Module module, std::string schema)
      : path_(std::move(path)), module_(std::move(module)), schema_(std::move(schema)) {}
  std::string schema() const override { return schema_; }

  torch::Tensor run(const std::vector<float>& audio, const std::vector<std::int64_t>* phone_ids,
                    const std::vector<std::int64_t>* durations) override {
    torch::NoGradGuard no_grad;
    std::vector<c10::IValue> inputs;
    inputs.emplace_back(torch::from_blob(const_cast<float*>(audio.data()), {static_cast<std::int64_t>(audio.size())},
                                         torch::kFloat32)
                            .clone());
    auto opt = [](const std::vector<std::int64_t>* v) -> c10::IValue {
      if (v == nullptr) return c10::IValue();
      return torch::tensor(*v, torch::kInt64);
    };
    inputs.push_back(opt(phone_ids));
    inputs.push_back(opt(durations));
    c10::IValue out;
    try {
      out = module_.forward(inputs);
    } catch (const c10::Error& e) {
      throw ModelError(fmt::format("{}: its forward failed: {}", path_.string(), e.what_without_backtrace()));
    }
    TB_CHECK(out.isTensor(), ModelError, "{}: forward returned {}, not a Tensor", path_.string(), out.tagKind());
    auto t = out.toTensor();
    TB_CHECK(t.dim() == 2 && t.size(1) % 3 == 0 && t.is_floating_point(), ModelError,
             "{}: forward returned a {} tensor of shape {}; talkbench needs float vertices [T, 3 N_v]",
             path_.string(), std::string(c10::toString(t.scalar_type())), script_shape_text(t));
    return t.to(torch::kCPU).to(torch::kFloat32).contiguous();
  }

 private:
  std::filesystem::path path_;
  torch::jit::script::Module module_;
  std::string schema_;
};

}  // namespace

std::unique_ptr<TorchScriptModel> TorchScriptModel::open(const std::filesystem::path& path) {
  require_regular_file(path);  // torch::jit::load would block on a FIFO and read /dev/zero without end
  torch::jit::script::Module module;
  try {
    module = torch::jit::load(path.string(), torch::kCPU);
  } catch (const c10::Error& e) {
    std::string what = e.what_without_backtrace();
    if (const auto nl = what.find('\n'); nl != std::string::npos) what = what.substr(0, nl);
    throw ModelError(fmt::format("{}: not a TorchScript file torch::jit::load can read: {}", path.string(), what));
  }
  module.eval();
  const auto method = module.find_method("forward");
  TB_CHECK(method.has_value(), ModelError, "{}: the TorchScript module has no forward; talkbench runs {}",
           path.string(), kSignature);
  const c10::FunctionSchema& schema = method->function().getSchema();
  std::ostringstream text;
  text << schema;
  const auto& args = schema.arguments();
  const auto& rets = schema.returns();
  const bool ok = args.size() == 4 && is_tensor(args[1].type()) && is_optional_tensor(args[2].type()) &&
                  is_optional_tensor(args[3].type()) && rets.size() == 1 && is_tensor(rets[0].type());
  TB_CHECK(ok, ModelError, "{}: its forward is '{}'; talkbench runs {} (docs/model.md)", path.string(), text.str(),
           kSignature);
  return std::make_unique<Impl>(path, std::move(module), text.str());
}

}  // namespace tb
