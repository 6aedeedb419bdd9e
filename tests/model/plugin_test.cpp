#include "model/plugin.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "datasets/formats/npy.h"
#include "tests/support/test_support.h"

namespace {

TEST(ModelPlugin, ReportsItsAbiAndTorchVersion) {
  const TbModelPlugin* p = tb_model_plugin();
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(p->abi_version, TB_MODEL_ABI_VERSION);
  EXPECT_EQ(std::string(p->torch_version).rfind("1.", 0), 0u) << p->torch_version;
}

TEST(ModelPlugin, SelfTestRunsAMatrixProduct) {
  char buf[256];
  EXPECT_EQ(tb_model_plugin()->self_test(buf, sizeof buf), 0) << buf;
  EXPECT_NE(std::string(buf).find("matmul ok (sum 262144"), std::string::npos) << buf;
}

}  // namespace

namespace {

struct Collected {
  std::vector<float> values;
  std::vector<std::int64_t> shape;
};

void collect(void* context, const TbArray* a) {
  auto* c = static_cast<Collected*>(context);
  c->shape.assign(a->shape, a->shape + a->ndim);
  std::int64_t n = 1;
  for (auto s : c->shape) n *= s;
  c->values.assign(a->data, a->data + n);
}

// A user's TorchScript model through the C ABI: the committed good.pt gives
// the output PyTorch gave for it (tests/fixtures/model/make_model_fixtures.py).
TEST(ModelPlugin, RunsATorchScriptModelAsPyTorchDoes) {
  const TbModelPlugin* p = tb_model_plugin();
  void* m = nullptr;
  char info[4096], err[4096];
  const std::string good = tb::testing::fixture("model/torchscript/good.pt").string();
  ASSERT_EQ(p->open_torchscript(good.c_str(), &m, info, sizeof info, err, sizeof err), 0) << err;
  EXPECT_NE(std::string(info).find("Tensor? phone_ids"), std::string::npos) << info;
  const std::vector<float> audio = tb::read_npy(tb::testing::fixture("model/clip_a.npy")).to_vector<float>();
  Collected out;
  ASSERT_EQ(p->run_torchscript(m, audio.data(), static_cast<std::int64_t>(audio.size()), nullptr, nullptr, 0, collect,
                               &out, err, sizeof err),
            0)
      << err;
  p->close_torchscript(m);
  const tb::NdArray expected = tb::read_npy(tb::testing::fixture("model/torchscript/good_clip_a_vertices.npy"));
  ASSERT_EQ(out.shape, expected.shape);
  const std::vector<float> e = expected.to_vector<float>();
  double worst = 0;
  for (std::size_t i = 0; i < e.size(); ++i) worst = std::max(worst, std::abs(static_cast<double>(out.values[i]) - e[i]));
  EXPECT_LT(worst, 1e-5);
}

TEST(ModelPlugin, RefusesTorchScriptOfAnotherSignatureOrResult) {
  const TbModelPlugin* p = tb_model_plugin();
  void* m = nullptr;
  char info[4096], err[4096];
  const std::string wrong = tb::testing::fixture("model/torchscript/wrong_signature.pt").string();
  EXPECT_EQ(p->open_torchscript(wrong.c_str(), &m, info, sizeof info, err, sizeof err), 1);
  EXPECT_NE(std::string(err).find("Tensor x, int k"), std::string::npos) << err;
  const std::string tuple = tb::testing::fixture("model/torchscript/tuple_output.pt").string();
  EXPECT_EQ(p->open_torchscript(tuple.c_str(), &m, info, sizeof info, err, sizeof err), 1);
  EXPECT_NE(std::string(err).find("-> ((Tensor, Tensor))"), std::string::npos) << err;
  const std::string notfile = tb::testing::fixture("model/clip_a.npy").string();
  EXPECT_EQ(p->open_torchscript(notfile.c_str(), &m, info, sizeof info, err, sizeof err), 1);
  EXPECT_NE(std::string(err).find("not a TorchScript file"), std::string::npos) << err;
}

}  // namespace
