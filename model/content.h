#pragma once
// The content input of the network (DESIGN.md section 7): an aligned
// transcript as phone ids with durations in Mel frames, and the content edits
// (replacing or muting words) applied to the alignment before that.
//
// Frames: the driving audio's Mel frames (speech/mel.h), T = 1 + floor(N / 256)
// at 16 kHz, frame t centred at t * frame_s (frame_s = 0.016 s).
//
// Example: phones sil [0, 0.1), HH [0.1, 0.21), AH0 [0.21, 0.3) over T = 25
// frames of 16 ms give the track
//   ids {1, phone_id("HH"), phone_id("AH0"), 1}, frames {6, 7, 6, 6}
// (boundaries round(0.1 / 0.016) = round(6.25) = 6, round(13.125) = 13,
// round(18.75) = 19, and the trailing silence to 25).

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/alignment.h"

namespace tb {

struct PhoneTrack {
  std::vector<std::int64_t> ids;     // phone ids (model/phones.h), one per segment, silence segments included
  std::vector<std::int64_t> frames;  // each segment's length in frames (>= 0; sum == total_frames)
  std::vector<std::string> labels;   // the phone labels as aligned; "sil" for every silence segment
  std::int64_t total_frames = 0;     // the Mel frame count of the driving audio
};

// The phones of `alignment` in time order as segments:
//   - a gap between two phones, before the first or after the last becomes a
//     silence segment (gaps up to 1e-6 s are taken as touching);
//   - every silence label (core/alignment.h is_silence) is id 1; adjacent
//     silence segments merge into one;
//   - segment boundaries are b = round(time / frame_s) (round half away from
//     zero), clamped to [0, total_frames], each taken from the absolute time,
//     so no rounding accumulates; the first boundary is 0 and the last is
//     total_frames (the last segment is extended or clipped to the audio's
//     end), hence the lengths sum to total_frames exactly;
//   - a phone wholly after the audio's end (or shorter than half a frame)
//     gets 0 frames and is kept; a silence segment of 0 frames is dropped.
// name: the alignment's file, for messages. words are not read.
// Throws ConfigError naming `name` on: no phone intervals at all; an unknown
// phone label (with the closest labels, model/phones.h); "<pad>" as a label;
// a time that is not finite, negative, or an end before its start; phones
// out of order or overlapping by more than 1e-6 s (naming both); total_frames
// < 1; frame_s not finite or not > 0.
// Example: see the top of this file.
PhoneTrack phone_track(const Alignment& alignment, std::int64_t total_frames, double frame_s, const std::string& name);

// One content edit: the words to find and, unless mute, the words said instead.
struct ContentEdit {
  std::vector<std::string> words;        // normalised (speech/text_norm.h), never empty
  std::vector<std::string> replacement;  // normalised; empty for a mute
  bool mute = false;                     // true: the words become silence
};

// "watch cartoons=read books" -> {words {watch, cartoons}, replacement {read, books}}.
// Both sides are normalised with normalise_text ("Cartoons," -> cartoons,
// "2" -> two). Throws ConfigError naming the spec when there is no '=', more
// than one, or a side without a word, or on invalid UTF-8.
ContentEdit parse_replace(std::string_view spec);

// "watch cartoons" -> {words {watch, cartoons}, mute}. Throws ConfigError
// naming the spec on a spec without a word, one with '=' (a replacement), or
// invalid UTF-8.
ContentEdit parse_mute(std::string_view spec);

// The time span an edit changed and what it did ("replace \"watch cartoons\"
// with \"read books\"", "mute \"watch cartoons\"").
struct EditedSpan {
  double start_s = 0.0;
  double end_s = 0.0;
  std::string description;
};

struct EditResult {
  Alignment alignment;
  std::vector<EditedSpan> spans;  // one per edit, in the edits' order
};

// Applies the edits to an alignment (words and phones tiers, each in time order).
// Finding: an edit's words (normalised again, so raw words work too) are
// matched against the word intervals, each label normalised
// (case- and punctuation-insensitive; a label may give several words, "1999"
// -> nineteen ninety nine, and is matched whole). Consecutive words of the
// tier must match; silence intervals (empty or silence labels) between them
// are skipped. The first occurrence is taken. The edit's span runs from the
// first matched word's start to the last one's end.
// Replace: every phone inside the span is removed (a phone that crosses a span
// edge keeps its part outside) and the replacement's phones (g2p of the
// replacement words, speech/g2p.h) fill the span exactly, each phone's share
// proportional to its lexicon duration (lexicon_duration_s): with durations
// d_1..d_n and D = sum d, phone k spans
//   [s + (e - s) (d_1 + ... + d_{k-1}) / D, s + (e - s) (d_1 + ... + d_k) / D],
// the last ending at e exactly. The word intervals of the span (and any
// silence intervals between them) are replaced by the new words, each from
// its first phone's start to its last phone's end.
// Mute: the span's phones become one silence phone "sil" [s, e] and its word
// intervals are removed.
// Every interval outside the edited spans is copied unchanged. Intervals stay
// sorted by time. The cross-word "the" before a vowel rule of g2p applies
// within a replacement, not across its edges.
// name: the alignment's file, for messages.
// Throws ConfigError naming `name` on: an edit without words, a replace
// without replacement words or a mute with them; a phrase not in the
// alignment (naming the missing word and its closest words in the alignment,
// or saying that the words are there but not in that order); two edits whose
// spans share a word (naming both phrases and spans); word or phone tiers out
// of order or with times that are not finite. A word label with invalid
// UTF-8 is a FormatError naming `name`.
// Example: "we watch cartoons today" with watch [0.3, 0.6], cartoons
// [0.6, 1.2] and parse_replace("watch cartoons=read books") gives words
// we, read, books, today; phones R EH1 D B UH1 K S over [0.3, 1.2] (g2p's
// "read" is the lexicon's first entry, R EH1 D); spans {0.3, 1.2, "replace
// \"watch cartoons\" with \"read books\""}.
EditResult apply_edits(const Alignment& alignment, const std::vector<ContentEdit>& edits, const std::string& name);

// The typical duration of an ARPABET phone in seconds: flite's US English
// duration statistics (libflite_usenglish us_dur_stats, the mean of each
// phone in its training speech; stress does not change it, but AH0 is
// flite's reduced vowel "ax", 0.054 s, where AH1 and AH2 are "ah", 0.062 s).
// Silence labels take flite's pause, 0.2 s.
// Throws ConfigError on a label that is not ARPABET (as phone_id).
// Example: lexicon_duration_s("IY1") == 0.126115 (as float), lexicon_duration_s("D") == 0.050917.
double lexicon_duration_s(std::string_view phone);

}  // namespace tb
