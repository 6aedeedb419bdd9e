#pragma once
// A small declarative argument parser for the talkbench commands. Each option
// is declared once, bound to the field it sets, with its range or its names;
// the field's initial value is its default, and --help prints it.
//
//   ScoreOptions o;
//   ArgParser p("score", "Score predictions against a dataset split.");
//   p.option("--out", "DIR", "output folder", &o.out, /*required=*/true);
//   p.option("--bootstrap", "B", "bootstrap resamples", &o.bootstrap_resamples, Range{1, 100000});
//   p.option("--mm-per-unit", "Y", "millimetres per unit", &o.mm_per_unit, Range::left_open(0, 1e9));
//   p.option("--length", "min|pred_to_gt", "frame alignment", &o.length, length_policy_names());
//   p.seed("--seed", "N", "bootstrap seed", &o.seed);     // [0, 2^64 - 1]
//   p.multi("--pred", "ADAPTER:DIR[=LABEL]", "a method's predictions", &preds);
//   p.flag("--render", "also render", &render);
//   p.positional("PATH", "file or folder", &path);
//   if (!p.parse(args)) return 0;   // --help was printed
//
// parse() converts every value as it reads it and throws UsageError, one line
// naming the option (main turns it into exit code 2):
//   "score: unknown option --ot (did you mean --out?)"
//   "score: --bootstrap 4294969296 is outside [1, 100000]"
//   "score: --mm-per-unit -3 is outside (0, 1000000000]"
//   "score: --length max: expected min or pred_to_gt"
// A double must be finite ("nan", "inf" are refused).
//
// The default in --help, from the bound field's value when the option is
// declared:
//   - a help text holding "{}" gets it there ("libtorch threads (default {}; ...)");
//   - a help text that words its default itself ("(default: the dataset's)") is left as is;
//   - otherwise " (default X)" is appended when there is an X: a non-empty
//     string or path, a number inside its range (one outside it, such as 0
//     for "the layout's", is a "not given" the help words), an enum's name.
// Flags, repeatable and required options show none.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/enum_names.h"
#include "core/error.h"

namespace tb {

// The values a number option takes: [lo, hi], (lo, hi] or (lo, hi).
struct Range {
  double lo = 0, hi = 0;
  bool lo_open = false, hi_open = false;
  static Range left_open(double lo, double hi) { return {lo, hi, true, false}; }
  static Range open(double lo, double hi) { return {lo, hi, true, true}; }
  bool holds(double v) const;
  // "[1, 64]", "(0, 1000000000]"; `integer` prints the bounds as integers.
  std::string text(bool integer) const;
};

class ArgParser {
 public:
  ArgParser(std::string command, std::string summary);
  ArgParser(const ArgParser&) = delete;  // the bindings refer to it
  ArgParser& operator=(const ArgParser&) = delete;

  void positional(std::string name, std::string help, std::string* out, bool required = true);
  void positional(std::string name, std::string help, std::filesystem::path* out, bool required = true);
  // Every remaining argument (after the positionals before it): NAME... in --help.
  void positionals(std::string name, std::string help, std::vector<std::string>* out, bool required = true);

  // Text and paths, taken as given (an empty value is refused).
  void option(std::string name, std::string metavar, std::string help, std::string* field, bool required = false);
  void option(std::string name, std::string metavar, std::string help, std::filesystem::path* field,
              bool required = false);
  // An integer in `range` (int, std::int64_t, std::size_t, ...).
  template <class T>
    requires(std::is_integral_v<T> && !std::is_same_v<T, bool>)
  void option(std::string name, std::string metavar, std::string help, T* field, Range range) {
    add_integer(std::move(name), std::move(metavar), std::move(help), range, std::to_string(*field),
                range.holds(static_cast<double>(*field)),
                [field](long long v) { *field = static_cast<T>(v); });
  }
  void option(std::string name, std::string metavar, std::string help, double* field, Range range);
  // A seed: any integer in [0, 2^64 - 1], digits only.
  void seed(std::string name, std::string metavar, std::string help, std::uint64_t* field);
  // Numbers separated by commas ("0.5,1,2,4"), each in `range`.
  void option(std::string name, std::string metavar, std::string help, std::vector<double>* field, Range range);
  // One of an enum's names.
  template <class E>
  void option(std::string name, std::string metavar, std::string help, E* field, const EnumNames<E>& names) {
    const EnumNames<E>* table = &names;
    add(std::move(name), std::move(metavar), std::move(help), names.name(*field),
        [this, field, table](const Spec& s, const std::string& v) {
          if (const auto e = table->find(v)) {
            *field = *e;
            return;
          }
          refuse_name(s, v, table->names(), table->choices());
        });
  }
  // One of an enum's names, or none (the field's empty value: the help words what it means).
  template <class E>
  void option(std::string name, std::string metavar, std::string help, std::optional<E>* field,
              const EnumNames<E>& names) {
    const EnumNames<E>* table = &names;
    add(std::move(name), std::move(metavar), std::move(help), *field ? names.name(**field) : std::string(),
        [this, field, table](const Spec& s, const std::string& v) {
          if (const auto e = table->find(v)) {
            *field = *e;
            return;
          }
          refuse_name(s, v, table->names(), table->choices());
        });
  }
  // Any value with its parser (throwing ConfigError "expected ...", which is
  // bad usage naming the option and the value) and its name for the default
  // ("" shows none).
  template <class T>
  void option(std::string name, std::string metavar, std::string help, T* field,
              std::function<T(const std::string&)> parse, std::function<std::string(const T&)> show) {
    add(std::move(name), std::move(metavar), std::move(help), show ? show(*field) : std::string(),
        [this, field, parse](const Spec& s, const std::string& v) {
          try {
            *field = parse(v);
          } catch (const ConfigError& e) {
            throw UsageError(refusal(s, v, e.what()));
          }
        });
  }

  void multi(std::string name, std::string metavar, std::string help, std::vector<std::string>* out);
  void multi(std::string name, std::string metavar, std::string help, std::vector<std::filesystem::path>* out);
  // Sets *out to `value` when given: true, or false for a --no-X, or an
  // enum's value (--power: SpectrumPower::kPower).
  void flag(std::string name, std::string help, bool* out, bool value = true) {
    add_flag(std::move(name), std::move(help), [out, value] { *out = value; });
  }
  template <class T>
  void flag(std::string name, std::string help, T* out, T value) {
    add_flag(std::move(name), std::move(help), [out, value] { *out = value; });
  }
  // Free text printed after the option list in --help.
  void epilog(std::string text) { epilog_ = std::move(text); }

  // False when --help or -h was given (help printed to stdout).
  bool parse(const std::vector<std::string>& args);
  std::string help() const;
  // Whether the option (or flag) was on the command line.
  bool given(const std::string& name) const;
  // Writes every given option's value into its field again: for fields set
  // after parse() from elsewhere (an options file) that the command line
  // overrides.
  void reapply();

  // Typed conversions with their ranges, as the options above convert; for a
  // value the parser does not bind (a list item, a pair), naming `option`:
  //   "score: --bootstrap 4294969296 is outside [1, 100000]"
  double to_double(const std::string& option, const std::string& value, double lo, double hi,
                   bool lo_open = false) const;
  long long to_int(const std::string& option, const std::string& value, long long lo, long long hi) const;
  std::uint64_t to_seed(const std::string& option, const std::string& value) const;

 private:
  struct Spec {
    std::string name{}, metavar{}, help{};
    std::string shown_default{};  // "" shows none
    std::function<void(const Spec&, const std::string&)> set{};  // options: converts and writes the field
    std::string* value = nullptr;                 // positionals
    std::filesystem::path* path = nullptr;        // positionals
    std::vector<std::string>* values = nullptr;   // multi, positionals...
    std::vector<std::filesystem::path>* paths = nullptr;
    std::function<void()> flag{};                 // flags: sets the field
    bool required = false;
    bool seen = false;
    std::vector<std::string> given{};  // the values as given, for reapply()
  };
  void add(std::string name, std::string metavar, std::string help, std::string shown_default,
           std::function<void(const Spec&, const std::string&)> set, bool required = false);
  void add_flag(std::string name, std::string help, std::function<void()> set);
  void add_integer(std::string name, std::string metavar, std::string help, Range range, std::string shown,
                   bool in_range, std::function<void(long long)> write);
  [[noreturn]] void refuse_name(const Spec& s, const std::string& value, const std::vector<std::string>& names,
                                const std::string& choices) const;
  std::string refusal(const Spec& s, const std::string& value, const std::string& why) const;
  // The value in `range`, an integer when `integer` (the ranges of integers
  // lie within 2^53, so a double holds them exactly).
  double number(const std::string& option, const std::string& value, Range range, bool integer) const;
  Spec* find(const std::string& name);
  std::string command_, summary_, epilog_;
  std::vector<Spec> options_;
  std::vector<Spec> positionals_;
};

// The closest of `candidates` to `word` by edit distance, or "" when none is close.
std::string closest_match(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace tb
