#include "core/digest.h"

#include <random>
#include <string>

#include <gtest/gtest.h>

#include "core/atomic_file.h"
#include "core/digest_kernel.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

TEST(Digest, Xxh3ReferenceValueOfTheEmptyInput) {
  EXPECT_EQ(xxh3_64("", 0), 0x2d06800538d394c2ull);  // xxHash's XXH3_64bits("")
  EXPECT_EQ(FileDigest({"x", 0, 0x2d06800538d394c2ull}).hex(), "2d06800538d394c2");
}

TEST(Digest, Sse2AndAvx2KernelsAgreeAtEveryLength) {
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "no AVX2 on this CPU";
  std::mt19937_64 rng(3);
  std::string data(1 << 20, '\0');
  for (char& c : data) c = static_cast<char>(rng());
  const auto& a = detail::xxh3_sse2_kernel();
  const auto& b = detail::xxh3_avx2_kernel();
  for (std::size_t n : {0u, 1u, 3u, 16u, 17u, 128u, 129u, 240u, 241u, 1000u, 4096u, 65537u, 1u << 20})
    EXPECT_EQ(a.hash(data.data(), n), b.hash(data.data(), n)) << n;
}

TEST(Digest, StreamingEqualsOneShotAndFilesAgree) {
  std::string data(300000, '\0');
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>(i * 7 + i / 251);
  Xxh3 h;
  for (std::size_t at = 0; at < data.size(); at += 4099) h.update(data.data() + at, std::min<std::size_t>(4099, data.size() - at));
  EXPECT_EQ(h.value(), xxh3_64(data.data(), data.size()));
  EXPECT_EQ(h.bytes(), data.size());
  testing::TempDir dir;
  testing::write_bytes(dir / "f.bin", data);
  FileDigest read;
  EXPECT_EQ(read_file(dir / "f.bin", &read), data);
  EXPECT_EQ(read, digest_file(dir / "f.bin"));
  EXPECT_EQ(read.xxh3, h.value());
  EXPECT_EQ(read.bytes, data.size());
  data[123456] ^= 1;  // one bit flipped: another digest
  EXPECT_NE(xxh3_64(data.data(), data.size()), h.value());
}

}  // namespace
}  // namespace tb
