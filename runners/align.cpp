// talkbench align: forced alignment of audio and transcript to MFA-style
// TextGrids, one file or a whole dataset (speech/align_dataset.h).
#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "core/error.h"
#include "datasets/dataset.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "speech/align_dataset.h"

namespace tb {

int run_align(const Args& args) {
  AlignFileOptions fo;     // --audio
  AlignDatasetOptions o;   // --dataset
  AlignerOptions& ao = o.aligner;
  std::string dataset;
  ArgParser p("align", "Forced alignment of audio and transcript to an MFA-style TextGrid (pocketsphinx).");
  p.option("--audio", "FILE", "one audio file (wav, flac, ogg; any rate and channels)", &fo.audio);
  p.option("--text", "\"...\"", "its transcript", &fo.text);
  p.option("--transcript", "FILE", "its transcript in a text file", &fo.transcript);
  p.option("--out", "FILE", "the TextGrid to write (default: beside the audio, <audio>.TextGrid)", &fo.out);
  p.option("--dataset", "LAYOUT:DIR", "a whole dataset (LAYOUT may be left out: DIR alone is detected)", &dataset);
  p.option("--split", "NAME", "only the samples of this split (every part); default all", &o.split);
  p.option("--transcripts", "DIR|FILE.tsv", "transcripts kept apart: DIR/<id>.txt or .lab, or id TAB text lines",
           &o.transcripts);
  p.option("--out-dir", "DIR", "where the dataset's TextGrids go (default DIR/alignments)", &o.out_dir);
  p.option("--threads", "N", "worker threads for a dataset", &o.threads, Range{1, 64});
  p.flag("--force", "realign files whose TextGrid is already valid", &o.force);
  p.option("--phones-from", "TG|DIR",
           "place the words and phones of this TextGrid (a dataset: DIR/<id>.TextGrid) "
           "instead of g2p of the transcript",
           &fo.phones_from);
  p.option("--silence-prob", "P", "probability of each optional pause, in (0, 1)", &ao.silence_prob,
           Range::open(0, 1));
  p.option("--boundary-offset", "S",
           "seconds added to every boundary, |S| < 0.05 (default {}: frame edges, as MFA writes them; "
           "0.01 for the acoustic onsets of synthetic speech)",
           &ao.boundary_offset_s, Range::open(-0.05, 0.05));
  p.option("--model-dir", "DIR", "pocketsphinx acoustic model (default Debian's en-us)", &ao.model_dir);
  p.flag("--quiet", "no progress bar", &o.progress, false);
  p.epilog(
      "Output: tiers \"words\" and \"phones\" (ARPABET with stress), silences as empty intervals,\n"
      "tiling 0..duration. A dataset run keeps every valid TextGrid already there (unless --force),\n"
      "writes the others atomically, goes on past failures, lists them on stderr and in\n"
      "<out-dir>/align_report.json, and exits 1 when any sample failed.\n"
      "Examples:\n"
      "  talkbench align --audio a.wav --text \"bob bought a map\"            # writes a.TextGrid\n"
      "  talkbench align --dataset vocaset:/data/voca --transcripts voca.tsv --threads 2\n");
  if (!p.parse(args)) return 0;
  if (fo.audio.empty() == dataset.empty()) throw UsageError("align: give either --audio FILE or --dataset LAYOUT:DIR");
  const bool file = !fo.audio.empty();
  // The options of the other form.
  for (const char* name : file ? std::vector<const char*>{"--split", "--transcripts", "--out-dir"}
                               : std::vector<const char*>{"--text", "--transcript", "--out"}) {
    if (p.given(name))
      throw UsageError(fmt::format("align: {} is for {}, not {}", name, file ? "--dataset" : "--audio",
                                   file ? "--audio" : "--dataset"));
  }
  if (file) {
    const int given = !fo.text.empty() + !fo.transcript.empty() + !fo.phones_from.empty();
    if (given != 1) throw UsageError("align: give one of --text, --transcript and --phones-from with --audio");
    const AlignFileResult r = align_file(Aligner(ao), fo);
    int words = 0, phones = 0, pauses = 0;
    for (const Interval& w : r.alignment.words) words += !w.label.empty();
    for (const Interval& ph : r.alignment.phones) (ph.label.empty() ? pauses : phones) += 1;
    std::fputs(fmt::format("{}: {} words, {} phones, {} silences over {:.2f} s (aligned in {:.2f} s)\n", r.out.string(),
                           words, phones, pauses, r.duration_s, r.align_s)
                   .c_str(),
               stdout);
    return 0;
  }
  // The one [LAYOUT:]DIR parser (a folder named "/data/a:b" is a folder; a layout typo is named).
  const DatasetSpec spec = parse_dataset_spec(dataset);
  o.layout = spec.layout;
  o.root = spec.dir;
  o.phones_from = fo.phones_from;
  o.command = args;
  o.command.insert(o.command.begin(), "align");
  const AlignDatasetReport r = align_dataset(o);
  for (const AlignFailure& f : r.failures) std::fputs(fmt::format("align: {}: {}\n", f.id, f.error).c_str(), stderr);
  std::string line =
      fmt::format("{}: {} aligned, {} kept, {} failed of {} samples ({:.1f} s of audio in {:.1f} s)",
                  r.out_dir.string(), r.aligned, r.kept, r.failures.size(), r.listed, r.audio_s, r.wall_s);
  if (r.skipped_by_loader > 0) line += fmt::format("; {} items skipped by the loader", r.skipped_by_loader);
  std::fputs((line + "\n").c_str(), stdout);
  if (!r.failures.empty()) {
    throw DatasetError(fmt::format("align: {} of {} samples failed (listed above and in {})", r.failures.size(),
                                   r.listed, (r.out_dir / "align_report.json").string()));
  }
  return 0;
}

}  // namespace tb
