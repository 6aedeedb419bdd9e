#pragma once
// Praat TextGrid files: the long ("ooTextFile" with keys) and short formats,
// UTF-8 or UTF-16 (LE/BE, with a BOM or without one: sniff_text_encoding in
// text_encoding.h), interval and point tiers, "" escapes
// inside labels, labels spanning lines. A writer for the long format.
//
// MFA conventions for to_alignment(): the word tier is "words" or
// "<speaker> - words", the phone tier "phones" or "<speaker> - phones".

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/alignment.h"
#include "core/digest.h"

namespace tb {

struct TextGridPoint {
  double time_s = 0.0;
  std::string mark;
};

struct TextGridTier {
  std::string name;
  std::string tier_class;  // "IntervalTier" or "TextTier"
  double xmin = 0.0;
  double xmax = 0.0;
  std::vector<Interval> intervals;     // IntervalTier
  std::vector<TextGridPoint> points;   // TextTier
};

struct TextGrid {
  double xmin = 0.0;
  double xmax = 0.0;
  std::vector<TextGridTier> tiers;
  const TextGridTier* find_tier(const std::string& name) const;
};

// Throws FormatError naming the file and line: a file that is not a TextGrid,
// invalid UTF-8 or UTF-16, a count beyond what the file holds, intervals or
// points out of order or outside their tier's [xmin, xmax] (1e-6 s slack), a
// tier outside the grid's span, a time that is not a finite number
// ("a.TextGrid: line 16: an interval's xmax 'nan' is not a finite number").
TextGrid read_textgrid(const std::filesystem::path& path, FileDigest* digest = nullptr);
TextGrid parse_textgrid(std::string_view bytes, const std::string& name);
// Long format, UTF-8, atomic. Times print as the shortest text that reads
// back to the same double, so write then read gives the same grid.
void write_textgrid(const std::filesystem::path& path, const TextGrid& grid);
// The long-format text that write_textgrid writes.
std::string textgrid_text(const TextGrid& grid);

// Words and phones by the MFA conventions. Throws FormatError naming `name`
// when no phone tier is found.
Alignment to_alignment(const TextGrid& grid, const std::string& name);
// to_alignment(read_textgrid(path, digest), path): a TextGrid file's words and
// phones. Throws what the two throw.
Alignment read_textgrid_alignment(const std::filesystem::path& path, FileDigest* digest = nullptr);
// A two-tier (words, phones) TextGrid from an alignment, spanning
// [0, max(duration_s, alignment end)]; gaps become empty-label intervals, as
// Praat requires interval tiers to cover their span.
TextGrid from_alignment(const Alignment& alignment, double duration_s);

}  // namespace tb
