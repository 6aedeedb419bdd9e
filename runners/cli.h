#pragma once
// A small declarative argument parser for the talkbench commands.
//
//   ArgParser p("score", "Score predictions against a dataset split.");
//   p.option("--out", "DIR", "output folder", &out, /*required=*/true);
//   p.multi("--pred", "ADAPTER:DIR[=LABEL]", "a method's predictions", &preds);
//   p.flag("--json", "print JSON", &json);
//   p.positional("PATH", "file or folder", &path);
//   if (!p.parse(args)) return 0;   // --help was printed
//
// parse() throws UsageError ("score: unknown option --ot (did you mean --out?)")
// on a bad command line; main turns that into exit code 2.

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace tb {

class ArgParser {
 public:
  ArgParser(std::string command, std::string summary);

  void positional(std::string name, std::string help, std::string* out, bool required = true);
  // Every remaining argument (after the positionals before it): NAME... in --help.
  void positionals(std::string name, std::string help, std::vector<std::string>* out, bool required = true);
  void option(std::string name, std::string metavar, std::string help, std::string* out,
              bool required = false);
  void multi(std::string name, std::string metavar, std::string help, std::vector<std::string>* out);
  void flag(std::string name, std::string help, bool* out);
  // Free text printed after the option list in --help.
  void epilog(std::string text) { epilog_ = std::move(text); }

  // False when --help or -h was given (help printed to stdout).
  bool parse(const std::vector<std::string>& args);
  std::string help() const;

  // Typed conversions of option values with their ranges, throwing
  // UsageError naming the option, the value and the range (exit 2):
  //   "score: --bootstrap 4294969296 is outside [1, 100000]"
  //   "score: --mm-per-unit -3 is outside (0, 1e+09]"
  // A double must be finite ("nan", "inf" are refused); `lo_open` excludes lo.
  double to_double(const std::string& option, const std::string& value, double lo, double hi,
                   bool lo_open = false) const;
  long long to_int(const std::string& option, const std::string& value, long long lo, long long hi) const;
  // A seed: any integer in [0, 2^64 - 1], digits only.
  std::uint64_t to_seed(const std::string& option, const std::string& value) const;

 private:
  struct Spec {
    std::string name, metavar, help;
    std::string* value = nullptr;
    std::vector<std::string>* values = nullptr;
    bool* flag = nullptr;
    bool required = false;
    bool seen = false;
  };
  Spec* find(const std::string& name);
  std::string command_, summary_, epilog_;
  std::vector<Spec> options_;
  std::vector<Spec> positionals_;
};

// The closest of `candidates` to `word` by edit distance, or "" when none is close.
std::string closest_match(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace tb
