#pragma once
// What the runners' command tests share: the talkbench binary run as a user
// runs it (TB_TALKBENCH_BIN, set for runners_tests), a path quoted for its
// shell, and a file's text or JSON.
//
//   const auto r = cli_test::talkbench("train --dataset " + cli_test::q(dir) + " --out " + cli_test::q(out));
//   cli_test::read_json(out / "train.json")["status"]

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace tb::cli_test {

inline testing::CommandResult talkbench(const std::string& args) {
  return testing::run_command(std::string(TB_TALKBENCH_BIN) + " " + args);
}

// The path in single quotes (test paths hold no quote).
inline std::string q(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

// The file's bytes; "" when it cannot be read.
inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline nlohmann::json read_json(const std::filesystem::path& p) { return nlohmann::json::parse(read_text(p)); }

}  // namespace tb::cli_test
