#include "runners/cli.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <fmt/format.h>

#include "core/error.h"
#include "core/strings.h"
#include "datasets/dataset.h"

namespace tb {


std::string closest_match(const std::string& word, const std::vector<std::string>& candidates) {
  const std::vector<std::string> near = closest_names(word, candidates, 1);
  return near.empty() ? "" : near.front();
}

ArgParser::ArgParser(std::string command, std::string summary)
    : command_(std::move(command)), summary_(std::move(summary)) {}

void ArgParser::positional(std::string name, std::string help, std::string* out, bool required) {
  positionals_.push_back({std::move(name), "", std::move(help), out, nullptr, nullptr, required});
}
void ArgParser::positionals(std::string name, std::string help, std::vector<std::string>* out, bool required) {
  positionals_.push_back({std::move(name) + "...", "", std::move(help), nullptr, out, nullptr, required});
}
void ArgParser::option(std::string name, std::string metavar, std::string help, std::string* out,
                       bool required) {
  options_.push_back({std::move(name), std::move(metavar), std::move(help), out, nullptr, nullptr, required});
}
void ArgParser::multi(std::string name, std::string metavar, std::string help, std::vector<std::string>* out) {
  options_.push_back({std::move(name), std::move(metavar), std::move(help), nullptr, out, nullptr, false});
}
void ArgParser::flag(std::string name, std::string help, bool* out) {
  options_.push_back({std::move(name), "", std::move(help), nullptr, nullptr, out, false});
}

ArgParser::Spec* ArgParser::find(const std::string& name) {
  for (auto& s : options_) {
    if (s.name == name) return &s;
  }
  return nullptr;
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
                                     near.empty() ? "" : fmt::format(" (did you mean {}?)", near),
                                     command_));
      }
      if (spec->flag) {
        if (inline_value) throw UsageError(fmt::format("{}: {} takes no value", command_, arg));
        *spec->flag = true;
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
      } else {
        if (spec->seen) throw UsageError(fmt::format("{}: {} given twice", command_, arg));
        *spec->value = value;
      }
      spec->seen = true;
      continue;
    }
    if (next_positional >= positionals_.size()) {
      throw UsageError(fmt::format("{}: unexpected argument '{}'; see 'talkbench {} --help'", command_, arg,
                                   command_));
    }
    Spec& p = positionals_[next_positional];
    if (arg.empty()) throw UsageError(fmt::format("{}: {} is empty", command_, p.name));
    if (p.values) {  // takes the rest
      p.values->push_back(arg);
    } else {
      *p.value = arg;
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
      throw UsageError(fmt::format("{}: missing {} {}; see 'talkbench {} --help'", command_, s.name,
                                   s.metavar, command_));
    }
  }
  return true;
}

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
    std::string help = s.help;
    if (s.required) help += " (required)";
    if (s.values) help += " (repeatable)";
    out += line(left, help);
  }
  out += line("-h, --help", "show this help");
  if (!epilog_.empty()) out += "\n" + epilog_ + "\n";
  return out;
}

double ArgParser::to_double(const std::string& option, const std::string& value, double lo, double hi,
                            bool lo_open) const {
  const std::string range = fmt::format("{}{}, {}]", lo_open ? "(" : "[", lo, hi);
  double v = 0.0;
  try {
    std::size_t used = 0;
    v = std::stod(value, &used);
    if (used != value.size()) throw std::invalid_argument(value);
  } catch (const std::out_of_range&) {
    throw UsageError(fmt::format("{}: {} {} is outside {}", command_, option, value, range));
  } catch (const std::exception&) {
    throw UsageError(fmt::format("{}: {} expects a number in {}, got '{}'", command_, option, range, value));
  }
  const bool inside = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  if (!inside) throw UsageError(fmt::format("{}: {} {} is outside {}", command_, option, value, range));
  return v;
}

long long ArgParser::to_int(const std::string& option, const std::string& value, long long lo, long long hi) const {
  long long v = 0;
  try {
    std::size_t used = 0;
    v = std::stoll(value, &used);
    if (used != value.size()) throw std::invalid_argument(value);
  } catch (const std::out_of_range&) {
    throw UsageError(fmt::format("{}: {} {} is outside [{}, {}]", command_, option, value, lo, hi));
  } catch (const std::exception&) {
    throw UsageError(fmt::format("{}: {} expects an integer in [{}, {}], got '{}'", command_, option, lo, hi, value));
  }
  if (v < lo || v > hi) throw UsageError(fmt::format("{}: {} {} is outside [{}, {}]", command_, option, value, lo, hi));
  return v;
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
