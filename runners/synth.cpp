#include <cstdio>
#include <filesystem>
#include <string>

#include <fmt/format.h>

#include "core/error.h"
#include "datasets/synth/synth.h"
#include "runners/cli.h"
#include "runners/commands.h"

namespace tb {

int run_synth(const Args& args) {
  SynthOptions o;
  std::filesystem::path out;
  ArgParser p("synth", "Write a synthetic corpus (flite speech, procedural head, phone-driven motion) in a dataset layout.");
  p.option("--layout", "NAME", "vocaset | vocaset-original | biwi | esd | ljspeech (default {})", &o.layout);
  p.option("--subjects", "N", "subjects (speakers; ljspeech: chapters), default {}; esd at most 10", &o.subjects,
           Range{1, 1000});
  p.option("--sentences", "M", "sentences per subject (esd: per emotion), default {}", &o.sentences, Range{1, 9999});
  p.seed("--seed", "S", "seed of every random choice", &o.seed);
  p.option("--fps", "F", "vertex frame rate (default: the layout's, vocaset 60, biwi 25)", &o.fps, Range{0, 240});
  p.option("--threads", "T", "worker threads (default {}; the output does not depend on it)", &o.threads,
           Range{1, 64});
  p.flag("--head-motion", "add a small rigid head rotation (off by default)", &o.head_motion);
  p.flag("--quiet", "no progress lines", &o.progress, false);
  p.option("--out", "DIR", "output folder", &out, /*required=*/true);
  p.epilog(
      "Same options, same bytes. Every layout also gets alignments/<id>.TextGrid and synth.json;\n"
      "mesh layouts get head.ply, landmarks_68.txt and regions/{lips,upper_face}.txt.\n"
      "Example: talkbench synth --layout vocaset --subjects 8 --sentences 40 --seed 1 --out /tmp/voca\n");
  if (!p.parse(args)) return 0;
  // Each field of SynthOptions is the option of its name: a bad value is bad
  // usage, said in the option's words ("synth: --layout 'nosuch' is not one of ...").
  try {
    o.check();
  } catch (const ConfigError& e) {
    std::string what = e.what();
    if (what.rfind("SynthOptions.", 0) == 0) what = "--" + what.substr(std::string("SynthOptions.").size());
    throw UsageError("synth: " + what);
  }
  const SynthSummary r = write_synthetic_corpus(o, out);
  std::string line = fmt::format("{}: {} layout, {} subjects, {} sequences, {:.1f} s of audio", out.string(), r.layout,
                                 r.subjects.size(), r.sequences, r.duration_s);
  if (r.frames > 0) line += fmt::format(", {} frames at {} fps of {} vertices ({})", r.frames, r.fps, r.vertices, r.units);
  line += fmt::format(", {:.1f} MB\n", static_cast<double>(r.bytes) / 1e6);
  std::fputs(line.c_str(), stdout);
  return 0;
}

}  // namespace tb
