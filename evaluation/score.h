#pragma once
// A score run: several methods' predictions scored against one dataset
// split on the same sequences, written as a run folder (docs/run_dir.md):
// metrics.csv, summary.json, maps/ and the per-sequence results/. The
// tables and report.html are generated from summary.json by reports/
// (write_run_reports); `talkbench score`, `demo` and `ablate` call both.
//
//   ScoreOptions o;  ...                       // evaluation/inputs.h
//   ScoreResult r = score_run(o);              // r.summary is summary.json
//
// What happens, in order:
//  1. Every input is opened and checked (evaluation/inputs.h).
//  2. Per method (a progress bar each), per sequence: the prediction is
//     chosen by the identity (evaluation/identity.h) and scored; each scored
//     sequence is written, atomically, to its result file with a fingerprint
//     of everything that changes its values (evaluation/result_cache.h), and
//     a rerun with the same OUT reuses the results whose fingerprint matches.
//  3. Robustness: lengths follow `length` (pred_to_gt with a short prediction
//     skips that sequence with the reason); NaN or Inf in a prediction skips
//     the sequence, counted and listed; a prediction whose vertex count differs
//     from the dataset's is a ShapeError naming the file; a sequence without a
//     prediction is listed as skipped.
//  4. Aggregates over the sequences scored by EVERY entry (so methods compare
//     on the same sequences) and paired comparisons (evaluation/summary.h),
//     then metrics.csv, maps/ and summary.json.
//
// Test hooks: the environment variable TB_SCORE_KILL_AFTER=N raises SIGKILL
// after N sequences were scored and written (to test resuming);
// TB_SCORE_INTERRUPT_AFTER=N raises SIGINT there (Ctrl-C: the run stops
// before the next sequence, core/interrupt.h).

#include "evaluation/inputs.h"
#include "evaluation/score_result.h"

namespace tb {

// Throws ConfigError / DatasetError / FormatError / ShapeError / IoError with
// one line naming what is wrong.
ScoreResult score_run(const ScoreOptions& options);

}  // namespace tb
