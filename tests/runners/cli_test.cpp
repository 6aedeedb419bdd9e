#include "runners/cli.h"


#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "runners/commands.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

testing::CommandResult run_talkbench(const std::string& args) {
  return testing::run_command(std::string(TB_TALKBENCH_BIN) + " " + args);
}

TEST(ArgParser, ParsesOptionsFlagsAndPositionals) {
  std::string out, path;
  std::vector<std::string> preds;
  bool json = false;
  ArgParser p("score", "Score.");
  p.option("--out", "DIR", "output", &out, true);
  p.multi("--pred", "A:DIR", "predictions", &preds);
  p.flag("--json", "json", &json);
  p.positional("PATH", "a path", &path);
  ASSERT_TRUE(p.parse({"x", "--out", "o", "--pred=a:1", "--pred", "b:2", "--json"}));
  EXPECT_EQ(out, "o");
  EXPECT_EQ(path, "x");
  EXPECT_EQ(preds, (std::vector<std::string>{"a:1", "b:2"}));
  EXPECT_TRUE(json);
}

TEST(ArgParser, UsageErrorsSayWhat) {
  std::string out;
  ArgParser p("score", "Score.");
  p.option("--out", "DIR", "output", &out, true);
  try {
    p.parse({"--ot", "x"});
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown option --ot (did you mean --out?)"), std::string::npos) << e.what();
  }
  EXPECT_THROW(p.parse({}), UsageError);           // --out is required
  EXPECT_THROW(p.parse({"--out"}), UsageError);    // needs a value
  EXPECT_THROW(p.parse({"--out", "a", "stray"}), UsageError);
  EXPECT_THROW(p.to_double("--scale", "1x", 0, 10), UsageError);
  EXPECT_EQ(p.to_int("--n", "12", 1, 20), 12);
}

// An empty value is refused for every option, given apart or with '='
// (`--out ""` once named the folder "", `--shard ""` ran the whole split).
TEST(ArgParser, AnEmptyValueIsRefusedNamingTheOption) {
  std::string out, shard;
  std::vector<std::string> preds;
  auto message = [&](const std::vector<std::string>& args) {
    ArgParser p("score", "Score.");
    p.option("--out", "DIR", "output", &out);
    p.option("--shard", "I/N", "part", &shard);
    p.multi("--pred", "ADAPTER:DIR", "a method", &preds);
    try {
      p.parse(args);
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string("no UsageError");
  };
  EXPECT_EQ(message({"--out", ""}), "score: --out needs a value (DIR), got an empty one");
  EXPECT_EQ(message({"--shard="}), "score: --shard needs a value (I/N), got an empty one");
  EXPECT_EQ(message({"--pred", "generic:a", "--pred", ""}), "score: --pred needs a value (ADAPTER:DIR), got an empty one");
  EXPECT_EQ(message({"--out", "o", "--shard", "1/2"}), "no UsageError");
}

// Every numeric option has a checked range: a value outside it is bad usage
// (exit 2) naming the option, the value and the range; nothing wraps or grows.
TEST(ArgParser, NumbersOutsideTheirRangeAreRefusedNamingTheRange) {
  std::string out;
  ArgParser p("score", "Score.");
  auto message = [](auto f) {
    try {
      f();
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string("no UsageError");
  };
  EXPECT_EQ(message([&] { p.to_int("--bootstrap", "4294969296", 1, 100000); }),
            "score: --bootstrap 4294969296 is outside [1, 100000]");  // once wrapped to 2000
  EXPECT_EQ(message([&] { p.to_int("--bootstrap", "99999999999999999999", 1, 100000); }),
            "score: --bootstrap 99999999999999999999 is outside [1, 100000]");
  EXPECT_EQ(message([&] { p.to_int("--bootstrap", "1e9", 1, 100000); }),
            "score: --bootstrap expects an integer in [1, 100000], got '1e9'");
  EXPECT_EQ(message([&] { p.to_double("--mm-per-unit", "-3", 0, 1e9, true); }),
            "score: --mm-per-unit -3 is outside (0, 1000000000]");  // once replaced by 1000
  EXPECT_EQ(message([&] { p.to_double("--mm-per-unit", "0", 0, 1e9, true); }),
            "score: --mm-per-unit 0 is outside (0, 1000000000]");   // once reported metres as mm
  EXPECT_EQ(message([&] { p.to_double("--scale", "nan", 0, 10, true); }), "score: --scale nan is outside (0, 10]");
  EXPECT_EQ(message([&] { p.to_double("--scale", "inf", 0, 10, true); }), "score: --scale inf is outside (0, 10]");
  EXPECT_EQ(message([&] { p.to_double("--scale", "1e999", 0, 10, true); }), "score: --scale 1e999 is outside (0, 10]");
  EXPECT_EQ(p.to_double("--scale", "10", 0, 10, true), 10.0);
  EXPECT_EQ(message([&] { p.to_seed("--seed", "-1"); }),
            "score: --seed expects an integer in [0, 18446744073709551615], got '-1'");
  EXPECT_EQ(message([&] { p.to_seed("--seed", "18446744073709551616"); }),
            "score: --seed expects an integer in [0, 18446744073709551615], got '18446744073709551616'");
  EXPECT_EQ(p.to_seed("--seed", "18446744073709551615"), 18446744073709551615ull);
}

// Each option is declared once, bound to its field: the value converted and
// range-checked as it is read, the default in --help from the field.
TEST(ArgParser, TypedOptionsSetTheirFieldsAndPrintTheirDefaults) {
  enum class Mode { kFast, kSlow };
  const EnumNames<Mode> modes = {{"fast", Mode::kFast}, {"slow", Mode::kSlow}};
  int steps = 1000;
  double lr = 1e-3, scale = 0;
  std::uint64_t seed = 0;
  std::filesystem::path out;
  std::vector<double> levels;
  Mode mode = Mode::kFast;
  std::optional<Mode> pool;
  bool keep = true;
  ArgParser p("train", "Train.");
  p.option("--steps", "N", "optimiser steps", &steps, Range{1, 100000000});
  p.option("--lr", "X", "the peak (Stage II default {}; Stage I less)", &lr, Range::left_open(0, 10));
  p.option("--scale", "X", "factor (default: the layout's)", &scale, Range::left_open(0, 1e6));
  p.seed("--seed", "N", "the seed", &seed);
  p.option("--out", "DIR", "the run folder", &out, true);
  p.option("--levels", "W,...", "weights", &levels, Range::left_open(0, 1e6));
  p.option("--mode", "fast|slow", "the mode", &mode, modes);
  p.option("--pool", "fast|slow", "the pooling (default: each metric's)", &pool, modes);
  p.flag("--no-keep", "drop", &keep, false);
  const std::string h = p.help();
  EXPECT_NE(h.find("optimiser steps (default 1000)"), std::string::npos) << h;
  EXPECT_NE(h.find("the peak (Stage II default 0.001; Stage I less)"), std::string::npos) << h;
  EXPECT_NE(h.find("factor (default: the layout's)\n"), std::string::npos) << h;  // 0 is outside: worded
  EXPECT_NE(h.find("the seed (default 0)"), std::string::npos) << h;
  EXPECT_NE(h.find("the run folder (required)"), std::string::npos) << h;
  EXPECT_NE(h.find("weights\n"), std::string::npos) << h;
  EXPECT_NE(h.find("the mode (default fast)"), std::string::npos) << h;
  EXPECT_NE(h.find("the pooling (default: each metric's)\n"), std::string::npos) << h;
  ASSERT_TRUE(p.parse({"--steps", "12", "--lr=0.5", "--seed", "18446744073709551615", "--out", "o", "--levels",
                       "0.5,1,2", "--mode", "slow", "--pool", "fast", "--no-keep"}));
  EXPECT_EQ(steps, 12);
  EXPECT_EQ(lr, 0.5);
  EXPECT_EQ(seed, 18446744073709551615ull);
  EXPECT_EQ(out, "o");
  EXPECT_EQ(levels, (std::vector<double>{0.5, 1, 2}));
  EXPECT_EQ(mode, Mode::kSlow);
  EXPECT_EQ(pool, Mode::kFast);
  EXPECT_FALSE(keep);
  EXPECT_TRUE(p.given("--steps"));
  EXPECT_FALSE(p.given("--scale"));
  // Fields reset from elsewhere (an options file): the command line again over them.
  steps = 5;
  mode = Mode::kFast;
  keep = true;
  scale = 7;
  p.reapply();
  EXPECT_EQ(steps, 12);
  EXPECT_EQ(mode, Mode::kSlow);
  EXPECT_FALSE(keep);
  EXPECT_EQ(scale, 7);  // not given: left as set
}

TEST(ArgParser, BadValuesAreOneLineNamingTheOption) {
  enum class Mode { kFast, kSlow };
  const EnumNames<Mode> modes = {{"fast", Mode::kFast}, {"slow", Mode::kSlow}};
  auto message = [&](const std::vector<std::string>& args) {
    int steps = 1;
    double p_ = 0.5;
    std::vector<double> q;
    Mode mode = Mode::kFast;
    int part = 0;
    ArgParser p("cmd", "Cmd.");
    p.option("--steps", "N", "steps", &steps, Range{1, 64});
    p.option("--prob", "P", "probability", &p_, Range::open(0, 1));
    p.option("--q", "Q,...", "quantiles", &q, Range{0, 1});
    p.option("--mode", "fast|slow", "the mode", &mode, modes);
    p.option<int>("--part", "A|B", "a part", &part,
                  [](const std::string& v) -> int {
                    if (v == "A" || v == "B") return v == "A" ? 1 : 2;
                    throw ConfigError("expected A or B");
                  },
                  nullptr);
    try {
      p.parse(args);
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string("no UsageError");
  };
  EXPECT_EQ(message({"--steps", "65"}), "cmd: --steps 65 is outside [1, 64]");
  EXPECT_EQ(message({"--steps", "x"}), "cmd: --steps expects an integer in [1, 64], got 'x'");
  EXPECT_EQ(message({"--prob", "1"}), "cmd: --prob 1 is outside (0, 1)");
  EXPECT_EQ(message({"--prob", "0"}), "cmd: --prob 0 is outside (0, 1)");
  EXPECT_EQ(message({"--q", "0.5,2"}), "cmd: --q 2 is outside [0, 1]");
  EXPECT_EQ(message({"--mode", "slw"}), "cmd: --mode slw: expected fast or slow (did you mean 'slow'?)");
  EXPECT_EQ(message({"--mode", "x"}), "cmd: --mode x: expected fast or slow");
  EXPECT_EQ(message({"--part", "C"}), "cmd: --part C: expected A or B");
  EXPECT_EQ(message({"--steps", "2", "--steps", "3"}), "cmd: --steps given twice");
  EXPECT_EQ(message({"--mode", "slow", "--part", "B"}), "no UsageError");
}

TEST(Cli, NumericOptionsOutOfRangeExitTwoOnEveryCommand) {
  for (const char* args : {"score --dataset /x --pred faceformer:/y --out /z --bootstrap 4294969296",
                           "score --dataset /x --pred faceformer:/y --out /z --mm-per-unit -3",
                           "demo --subjects 100", "demo --seed -1", "synth --out /z --threads 0",
                           "synth --out /z --fps 1000", "render /z --size 1", "render /z --mask-quantiles 2"}) {
    const auto r = run_talkbench(args);
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.out;
    const bool names_range = r.out.find("is outside") != std::string::npos || r.out.find("expects an integer in") != std::string::npos;
    EXPECT_TRUE(names_range) << args << ": " << r.out;
  }
}

TEST(ArgParser, HelpListsEveryOption) {
  std::string out;
  bool flag = false;
  ArgParser p("render", "Render heatmaps.");
  p.option("--out", "DIR", "output folder", &out);
  p.flag("--json", "print JSON", &flag);
  const std::string h = p.help();
  EXPECT_NE(h.find("usage: talkbench render [options]"), std::string::npos) << h;
  EXPECT_NE(h.find("--out DIR"), std::string::npos);
  EXPECT_NE(h.find("--json"), std::string::npos);
  EXPECT_NE(h.find("-h, --help"), std::string::npos);
}

TEST(ClosestMatch, FindsNearNamesOnly) {
  EXPECT_EQ(closest_match("inspct", {"inspect", "score"}), "inspect");
  EXPECT_EQ(closest_match("zzzzzzzzzz", {"inspect", "score"}), "");
}

TEST(Cli, HelpListsTheCommandTable) {
  const testing::CommandResult r = run_talkbench("--help");
  EXPECT_EQ(r.exit_code, 0);
  for (const auto& c : commands()) EXPECT_NE(r.out.find(c.name), std::string::npos) << c.name;
}

TEST(Cli, VersionOpensTheModelPluginOnDemand) {
  const testing::CommandResult r = run_talkbench("--version");
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(r.out.rfind("talkbench ", 0), 0u) << r.out;
  EXPECT_NE(r.out.find("eigen 3."), std::string::npos) << r.out;
#ifdef TB_WITH_MODEL
  EXPECT_NE(r.out.find("libtorch 1."), std::string::npos) << r.out;
#endif
}

TEST(Cli, BadUsageExitsTwo) {
  EXPECT_EQ(run_talkbench("").exit_code, 2);
  const testing::CommandResult unknown = run_talkbench("inspct x");
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.out.find("did you mean 'inspect'"), std::string::npos) << unknown.out;
  EXPECT_EQ(run_talkbench("inspect").exit_code, 2);
  EXPECT_EQ(run_talkbench("inspect --bogus x").exit_code, 2);
}

TEST(Cli, UnreadableFileIsOneLineAndExitOne) {
  testing::TempDir dir;
  testing::write_bytes(dir / "bad.npy", "\x93NUMPY\x01");
  for (const std::string& path : {(dir / "bad.npy").string(), (dir / "missing.npy").string()}) {
    const testing::CommandResult r = run_talkbench("inspect " + path);
    EXPECT_EQ(r.exit_code, 1) << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
    EXPECT_NE(r.out.find(path), std::string::npos) << r.out;
  }
}

TEST(Cli, EveryCommandHasHelp) {
  for (const auto& c : commands()) {
    const testing::CommandResult r = run_talkbench(std::string(c.name) + " --help");
    EXPECT_EQ(r.exit_code, 0) << c.name << ": " << r.out;
    EXPECT_NE(r.out.find(std::string("usage: talkbench ") + c.name), std::string::npos) << r.out;
  }
}

TEST(Cli, TalkbenchDoesNotLinkLibtorch) {
  // The ELF's dynamic section must not name libtorch: the model layer is a plugin.
  const std::string out = testing::run_command(std::string("ldd ") + TB_TALKBENCH_BIN).out;
  ASSERT_NE(out.find("libc.so"), std::string::npos) << out;  // ldd worked
  EXPECT_EQ(out.find("libtorch"), std::string::npos) << out;
  EXPECT_EQ(out.find("libc10"), std::string::npos) << out;
}

TEST(Cli, TalkbenchDoesNotLinkVtk) {
  // Nor VTK (nor X11, which only its display check needs): the renders are the
  // plugin libtb_render.so, opened by render, score --render and demo --render.
  const std::string out = testing::run_command(std::string("ldd ") + TB_TALKBENCH_BIN).out;
  ASSERT_NE(out.find("libc.so"), std::string::npos) << out;  // ldd worked
  EXPECT_EQ(out.find("libvtk"), std::string::npos) << out;
  EXPECT_EQ(out.find("libX11"), std::string::npos) << out;
}

// A render plugin that cannot be opened: one line naming the path looked for,
// exit 1, and --render fails before any work (demo makes no corpus).
TEST(Cli, MissingRenderPluginIsOneLineNamingThePath) {
  testing::TempDir dir;
  const std::string missing = (dir / "nowhere" / "libtb_render.so").string();
  const std::string env = "TB_RENDER_PLUGIN='" + missing + "' ";
  const testing::CommandResult render = testing::run_command(env + TB_TALKBENCH_BIN + " render '" + dir.path().string() + "'");
  EXPECT_EQ(render.exit_code, 1) << render.out;
  EXPECT_EQ(std::count(render.out.begin(), render.out.end(), '\n'), 1) << render.out;
  EXPECT_EQ(render.out.rfind("talkbench: cannot open the render plugin libtb_render.so", 0), 0u) << render.out;
  EXPECT_NE(render.out.find(missing + ": no such file"), std::string::npos) << render.out;

  const auto out = dir / "demo";
  const testing::CommandResult demo =
      testing::run_command(env + TB_TALKBENCH_BIN + " demo --render --out '" + out.string() + "'");
  EXPECT_EQ(demo.exit_code, 1) << demo.out;
  EXPECT_NE(demo.out.find(missing + ": no such file"), std::string::npos) << demo.out;
  EXPECT_FALSE(std::filesystem::exists(out / "corpus"));
}

}  // namespace
}  // namespace tb
