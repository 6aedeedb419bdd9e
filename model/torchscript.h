#pragma once
// A user's TorchScript model (internal to libtb_model.so): the signature
// talkbench runs, checked when the file is opened (docs/model.md):
//   forward(self, audio: Tensor, phone_ids: Optional[Tensor], durations: Optional[Tensor]) -> Tensor
// audio float32 [S] at 16 kHz mono; phone_ids int64 [P] (model/phones.h) and
// durations int64 [P] (16 ms frames), or None when the caller has no
// alignment; the result float32 [T, 3 N_v] at the dataset's frame rate.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace tb {

class TorchScriptModel {
 public:
  // Throws ModelError naming the file: not loadable by torch::jit::load, or
  // its forward's schema is not the one above (the schema found is quoted).
  static std::unique_ptr<TorchScriptModel> open(const std::filesystem::path& path);
  virtual ~TorchScriptModel() = default;
  // The schema, e.g. "forward(__torch__.M self, Tensor audio, Tensor? phone_ids, Tensor? durations) -> Tensor".
  virtual std::string schema() const = 0;
  // Runs it; throws ModelError when the result is not a float [T, C] tensor
  // with C a multiple of 3, naming the file and what came back.
  virtual torch::Tensor run(const std::vector<float>& audio, const std::vector<std::int64_t>* phone_ids,
                            const std::vector<std::int64_t>* durations) = 0;
};

}  // namespace tb
