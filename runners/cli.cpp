#include "runners/cli.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "core/strings.h"

namespace tb {

std::string closest_match(const std::string& word, const std::vector<std::string>& candidates) {
  const std::vector<std::string> near = closest_names(word, candidates, 1);
  return near.empty() ? "" : near.front();
}

bool Range::holds(double v) const {
  return std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
}

std::string Range::text(bool integer) const {
  const std::string a = integer ? std::to_string(static_cast<long long>(lo)) : fmt::format("{}", lo);
  const std::string b = integer ? std::to_string(static_cast<long long>(hi)) : fmt::format("{}", hi);
  return fmt::format("{}{}, {}{}", lo_open ? "(" : "[", a, b, hi_open ? ")" : "]");
}

ArgParser::ArgParser(std::string command, std::string summary)
    : command_(std::move(command)), summary_(std::move(summary)) {}

void ArgParser::positional(std::string name, std::string help, std::string* out, bool required) {
  positionals_.push_back({.name = std::move(name), .help = std::move(help), .value = out, .required = required});
}
void ArgParser::positional(std::string name, std::string help, std::filesystem::path* out, bool required) {
  positionals_.push_back({.name = std::move(name), .help = std::move(help), .path = out, .required = required});
}
void ArgParser::positionals(std::string name, std::string help, std::vector<std::string>* out, bool required) {
  positionals_.push_back({.name = name + "...", .help = std::move(help), .values = out, .required = required});
}

void ArgParser::add(std::string name, std::string metavar, std::string help, std::string shown_default,
                    std::function<void(const Spec&, const std::string&)> set, bool required) {
  options_.push_back({.name = std::move(name),
                      .metavar = std::move(metavar),
                      .help = std::move(help),
                      .shown_default = required ? std::string() : std::move(shown_default),
                      .set = std::move(set),
                      .required = required});
}

void ArgParser::option(std::string name, std::string metavar, std::string help, std::string* field, bool required) {
  add(
      std::move(name), std::move(metavar), std::move(help), *field,
      [field](const Spec&, const std::string& v) { *field = v; }, required);
}
void ArgParser::option(std::string name, std::string metavar, std::string help, std::filesystem::path* field,
                       bool required) {
  add(
      std::move(name), std::move(metavar), std::move(help), field->string(),
      [field](const Spec&, const std::string& v) { *field = v; }, required);
}

void ArgParser::add_integer(std::string name, std::string metavar, std::string help, Range range, std::string shown,
                            bool in_range, std::function<void(long long)> write) {
  add(std::move(name), std::move(metavar), std::move(help), in_range ? std::move(shown) : std::string(),
      [this, range, write](const Spec& s, const std::string& v) {
        write(static_cast<long long>(number(s.name, v, range, true)));
      });
}

void ArgParser::option(std::string name, std::string metavar, std::string help, double* field, Range range) {
  add(std::move(name), std::move(metavar), std::move(help), range.holds(*field) ? fmt::format("{}", *field) : "",
      [this, field, range](const Spec& s, const std::string& v) { *field = number(s.name, v, range, false); });
}

void ArgParser::seed(std::string name, std::string metavar, std::string help, std::uint64_t* field) {
  add(std::move(name), std::move(metavar), std::move(help), std::to_string(*field),
      [this, field](const Spec& s, const std::string& v) { *field = to_seed(s.name, v); });
}

void ArgParser::option(std::string name, std::string metavar, std::string help, std::vector<double>* field,
                       Range range) {
  add(std::move(name), std::move(metavar), std::move(help), "",
      [this, field, range](const Spec& s, const std::string& v) {
        field->clear();
        std::stringstream ss(v);
        for (std::string item; std::getline(ss, item, ',');) field->push_back(number(s.name, item, range, false));
      });
}

void ArgParser::multi(std::string name, std::string metavar, std::string help, std::vector<std::string>* out) {
  options_.push_back({.name = std::move(name), .metavar = std::move(metavar), .help = std::move(help), .values = out});
}
void ArgParser::multi(std::string name, std::string metavar, std::string help,
                      std::vector<std::filesystem::path>* out) {
  options_.push_back({.name = std::move(name), .metavar = std::move(metavar), .help = std::move(help), .paths = out});
}
void ArgParser::add_flag(std::string name, std::string help, std::function<void()> set) {
  options_.push_back({.name = std::move(name), .help = std::move(help), .flag = std::move(set)});
}

ArgParser::Spec* ArgParser::find(const std::string& name) {
  for (auto& s : options_) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

bool ArgParser::given(const std::string& name) const {
  for (const auto& s : options_)
    if (s.name == name) return s.seen;
  throw InternalError(fmt::format("{}: no option {}", command_, name));
}

void ArgParser::reapply() {
  for (const auto& s : options_) {
    if (s.flag && s.seen) s.flag();
    if (s.set)
      for (const auto& v : s.given) s.set(s, v);
  }
}

bool ArgParser::parse(const std::vector<std::string>& args) {
  std::size_t next_positional = 0;
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string arg = args[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(help().c_str(), stdout);
      return false;
    }
    if (arg.size() > 2 && arg.rfind("--", 0) == 0) {
      std::string value;
      bool inline_value = false;
      if (const auto eq = arg.find('='); eq != std::string::npos) {
        value = arg.substr(eq + 1);
        arg = arg.substr(0, eq);
        inline_value = true;
      }
      Spec* spec = find(arg);
      if (spec == nullptr) {
        std::vector<std::string> names;
        for (const auto& s : options_) names.push_back(s.name);
        const std::string near = closest_match(arg, names);
        throw UsageError(fmt::format("{}: unknown option {}{}; see 'talkbench {} --help'", command_, arg,
                                     near.empty() ? "" : fmt::format(" (did you mean {}?)", near), command_));
      }
      if (spec->flag) {
        if (inline_value) throw UsageError(fmt::format("{}: {} takes no value", command_, arg));
        spec->flag();
        spec->seen = true;
        continue;
      }
      if (!inline_value) {
        if (i + 1 >= args.size()) {
          throw UsageError(fmt::format("{}: {} needs a value ({})", command_, arg, spec->metavar));
        }
        value = args[++i];
      }
      // An empty value is never meant: "--out ''" once named the folder "",
      // "--shard ''" ran the whole split.
      if (value.empty()) {
        throw UsageError(fmt::format("{}: {} needs a value ({}), got an empty one", command_, arg, spec->metavar));
      }
      if (spec->values) {
        spec->values->push_back(value);
      } else if (spec->paths) {
        spec->paths->push_back(value);
      } else {
        if (spec->seen) throw UsageError(fmt::format("{}: {} given twice", command_, arg));
        spec->set(*spec, value);
        spec->given.push_back(value);
      }
      spec->seen = true;
      continue;
    }
    if (next_positional >= positionals_.size()) {
      throw UsageError(fmt::format("{}: unexpected argument '{}'; see 'talkbench {} --help'", command_, arg, command_));
    }
    Spec& p = positionals_[next_positional];
    if (arg.empty()) throw UsageError(fmt::format("{}: {} is empty", command_, p.name));
    if (p.values) {  // takes the rest
      p.values->push_back(arg);
    } else {
      if (p.value) *p.value = arg;
      if (p.path) *p.path = arg;
      ++next_positional;
    }
    p.seen = true;
  }
  for (const auto& p : positionals_) {
    if (p.required && !p.seen) {
      throw UsageError(fmt::format("{}: missing {}; see 'talkbench {} --help'", command_, p.name, command_));
    }
  }
  for (const auto& s : options_) {
    if (s.required && !s.seen) {
      throw UsageError(
          fmt::format("{}: missing {} {}; see 'talkbench {} --help'", command_, s.name, s.metavar, command_));
    }
  }
  return true;
}

namespace {

// The help text with the option's default placed (see cli.h).
std::string with_default(const std::string& help, const std::string& shown) {
  if (const auto at = help.find("{}"); at != std::string::npos) return help.substr(0, at) + shown + help.substr(at + 2);
  if (shown.empty() || help.find("default") != std::string::npos) return help;
  return fmt::format("{} (default {})", help, shown);
}

}  // namespace

std::string ArgParser::help() const {
  std::string usage = fmt::format("usage: talkbench {}", command_);
  for (const auto& p : positionals_) usage += p.required ? " " + p.name : " [" + p.name + "]";
  if (!options_.empty()) usage += " [options]";
  std::string out = usage + "\n\n" + summary_ + "\n";
  auto line = [](const std::string& left, const std::string& help) {
    return left.size() < 30 ? fmt::format("  {:<30}{}\n", left, help)
                            : fmt::format("  {}\n  {:<30}{}\n", left, "", help);
  };
  if (!positionals_.empty()) {
    out += "\narguments:\n";
    for (const auto& p : positionals_) out += line(p.name, p.help);
  }
  out += "\noptions:\n";
  for (const auto& s : options_) {
    std::string left = s.name + (s.metavar.empty() ? "" : " " + s.metavar);
    std::string help = s.set ? with_default(s.help, s.shown_default) : s.help;
    if (s.required) help += " (required)";
    if (s.values || s.paths) help += " (repeatable)";
    out += line(left, help);
  }
  out += line("-h, --help", "show this help");
  if (!epilog_.empty()) out += "\n" + epilog_ + "\n";
  return out;
}

std::string ArgParser::refusal(const Spec& s, const std::string& value, const std::string& why) const {
  return fmt::format("{}: {} {}: {}", command_, s.name, value, why);
}

void ArgParser::refuse_name(const Spec& s, const std::string& value, const std::vector<std::string>& names,
                            const std::string& choices) const {
  const std::string near = closest_match(value, names);
  throw UsageError(refusal(
      s, value, fmt::format("expected {}{}", choices, near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near))));
}

double ArgParser::number(const std::string& option, const std::string& value, Range range, bool integer) const {
  const std::string text = range.text(integer);
  const std::string outside = fmt::format("{}: {} {} is outside {}", command_, option, value, text);
  double v = 0.0;
  try {
    std::size_t used = 0;
    v = integer ? static_cast<double>(std::stoll(value, &used)) : std::stod(value, &used);
    if (used != value.size()) throw std::invalid_argument(value);
  } catch (const std::out_of_range&) {
    throw UsageError(outside);
  } catch (const std::exception&) {
    throw UsageError(fmt::format("{}: {} expects {} in {}, got '{}'", command_, option,
                                 integer ? "an integer" : "a number", text, value));
  }
  if (!range.holds(v)) throw UsageError(outside);
  return v;
}

double ArgParser::to_double(const std::string& option, const std::string& value, double lo, double hi,
                            bool lo_open) const {
  return number(option, value, Range{lo, hi, lo_open, false}, false);
}

long long ArgParser::to_int(const std::string& option, const std::string& value, long long lo, long long hi) const {
  return static_cast<long long>(number(option, value, Range{static_cast<double>(lo), static_cast<double>(hi)}, true));
}

std::uint64_t ArgParser::to_seed(const std::string& option, const std::string& value) const {
  const bool digits = !value.empty() && value.size() <= 20 &&
                      std::all_of(value.begin(), value.end(), [](char c) { return c >= '0' && c <= '9'; });
  if (digits) {
    try {
      std::size_t used = 0;
      const unsigned long long v = std::stoull(value, &used);
      if (used == value.size()) return v;
    } catch (const std::exception&) {
    }
  }
  throw UsageError(
      fmt::format("{}: {} expects an integer in [0, 18446744073709551615], got '{}'", command_, option, value));
}

}  // namespace tb
