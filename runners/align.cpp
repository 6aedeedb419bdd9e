// talkbench align: forced alignment of audio and transcript to MFA-style
// TextGrids, one file or a whole dataset (speech/align_dataset.h).
#include <cmath>
#include <cstdio>
#include <string>
#include <tuple>

#include <fmt/format.h>

#include "core/error.h"
#include "datasets/dataset.h"
#include "runners/cli.h"
#include "runners/commands.h"
#include "speech/align_dataset.h"

namespace tb {

int run_align(const Args& args) {
  AlignerOptions ao;
  std::string audio, text, transcript, out, dataset, split, transcripts, phones_from, out_dir;
  std::string threads = "2", silence_prob = fmt::format("{:g}", ao.silence_prob), model_dir = ao.model_dir.string();
  std::string offset = fmt::format("{:g}", ao.boundary_offset_s);
  bool force = false, quiet = false;
  ArgParser p("align", "Forced alignment of audio and transcript to an MFA-style TextGrid (pocketsphinx).");
  p.option("--audio", "FILE", "one audio file (wav, flac, ogg; any rate and channels)", &audio);
  p.option("--text", "\"...\"", "its transcript", &text);
  p.option("--transcript", "FILE", "its transcript in a text file", &transcript);
  p.option("--out", "FILE", "the TextGrid to write (default: beside the audio, <audio>.TextGrid)", &out);
  p.option("--dataset", "LAYOUT:DIR", "a whole dataset (LAYOUT may be left out: DIR alone is detected)", &dataset);
  p.option("--split", "NAME", "only the samples of this split (every part); default all", &split);
  p.option("--transcripts", "DIR|FILE.tsv", "transcripts kept apart: DIR/<id>.txt or .lab, or id TAB text lines",
           &transcripts);
  p.option("--out-dir", "DIR", "where the dataset's TextGrids go (default DIR/alignments)", &out_dir);
  p.option("--threads", "N", "worker threads for a dataset (default 2)", &threads);
  p.flag("--force", "realign files whose TextGrid is already valid", &force);
  p.option("--phones-from", "TG|DIR",
           "place the words and phones of this TextGrid (a dataset: DIR/<id>.TextGrid) "
           "instead of g2p of the transcript",
           &phones_from);
  p.option("--silence-prob", "P", "probability of each optional pause, in (0, 1) (default 0.5)", &silence_prob);
  p.option("--boundary-offset", "S",
           "seconds added to every boundary, |S| < 0.05 (default 0: frame edges, as MFA writes them; "
           "0.01 for the acoustic onsets of synthetic speech)",
           &offset);
  p.option("--model-dir", "DIR", "pocketsphinx acoustic model (default Debian's en-us)", &model_dir);
  p.flag("--quiet", "no progress bar", &quiet);
  p.epilog(
      "Output: tiers \"words\" and \"phones\" (ARPABET with stress), silences as empty intervals,\n"
      "tiling 0..duration. A dataset run keeps every valid TextGrid already there (unless --force),\n"
      "writes the others atomically, goes on past failures, lists them on stderr and in\n"
      "<out-dir>/align_report.json, and exits 1 when any sample failed.\n"
      "Examples:\n"
      "  talkbench align --audio a.wav --text \"bob bought a map\"            # writes a.TextGrid\n"
      "  talkbench align --dataset vocaset:/data/voca --transcripts voca.tsv --threads 2\n");
  if (!p.parse(args)) return 0;
  ao.silence_prob = p.to_double("--silence-prob", silence_prob, 0.0, 1.0, /*lo_open=*/true);
  if (ao.silence_prob >= 1.0) throw UsageError(fmt::format("align: --silence-prob {} is outside (0, 1)", silence_prob));
  ao.boundary_offset_s = p.to_double("--boundary-offset", offset, -0.05, 0.05);
  if (std::abs(ao.boundary_offset_s) >= 0.05) {
    throw UsageError(fmt::format("align: --boundary-offset {} is outside (-0.05, 0.05)", offset));
  }
  ao.model_dir = model_dir;

  if (audio.empty() == dataset.empty()) throw UsageError("align: give either --audio FILE or --dataset LAYOUT:DIR");
  if (!audio.empty()) {
    for (const auto& [name, v] :
         {std::pair{"--split", &split}, {"--transcripts", &transcripts}, {"--out-dir", &out_dir}}) {
      if (!v->empty()) throw UsageError(fmt::format("align: {} is for --dataset, not --audio", name));
    }
    AlignFileOptions fo;
    fo.audio = audio;
    fo.text = text;
    fo.transcript = transcript;
    fo.phones_from = phones_from;
    fo.out = out;
    const int given = !text.empty() + !transcript.empty() + !phones_from.empty();
    if (given != 1) throw UsageError("align: give one of --text, --transcript and --phones-from with --audio");
    const Aligner aligner(ao);
    const AlignFileResult r = align_file(aligner, fo);
    int words = 0, phones = 0, pauses = 0;
    for (const Interval& w : r.alignment.words) words += !w.label.empty();
    for (const Interval& ph : r.alignment.phones) (ph.label.empty() ? pauses : phones) += 1;
    std::fputs(fmt::format("{}: {} words, {} phones, {} silences over {:.2f} s (aligned in {:.2f} s)\n", r.out.string(),
                           words, phones, pauses, r.duration_s, r.align_s)
                   .c_str(),
               stdout);
    return 0;
  }

  for (const auto& [name, v] : {std::pair{"--text", &text}, {"--transcript", &transcript}, {"--out", &out}}) {
    if (!v->empty()) throw UsageError(fmt::format("align: {} is for --audio, not --dataset", name));
  }
  AlignDatasetOptions o;
  // The one [LAYOUT:]DIR parser (a folder named "/data/a:b" is a folder; a layout typo is named).
  const DatasetSpec spec = parse_dataset_spec(dataset);
  o.layout = spec.layout;
  o.root = spec.dir;
  o.split = split;
  o.transcripts = transcripts;
  o.phones_from = phones_from;
  o.out_dir = out_dir;
  o.threads = static_cast<int>(p.to_int("--threads", threads, 1, 64));
  o.force = force;
  o.progress = !quiet;
  o.aligner = ao;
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
