#include "model/content.h"

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "metrics/closure.h"
#include "model/phones.h"
#include "speech/g2p.h"

namespace tb {
namespace {

using Ids = std::vector<std::int64_t>;
using Labels = std::vector<std::string>;

Alignment phones_only(const std::vector<Interval>& phones) {
  Alignment a;
  a.phones = phones;
  return a;
}

std::int64_t sum(const Ids& v) {
  std::int64_t s = 0;
  for (const auto x : v) s += x;
  return s;
}

// The message of the ConfigError that f throws ("" when it throws none).
template <typename F>
std::string content_error(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

void expect_same(const Interval& a, const Interval& b) {
  EXPECT_EQ(a.start_s, b.start_s) << a.label;
  EXPECT_EQ(a.end_s, b.end_s) << a.label;
  EXPECT_EQ(a.label, b.label);
}

// ---------------------------------------------------------------------------
// phone_track

TEST(PhoneTrack, WorkedExampleOfTheHeader) {
  const PhoneTrack t =
      phone_track(phones_only({{0.0, 0.1, "sil"}, {0.1, 0.21, "HH"}, {0.21, 0.3, "AH0"}}), 25, 0.016, "a.TextGrid");
  EXPECT_EQ(t.ids, (Ids{kSilencePhoneId, phone_id("HH"), phone_id("AH0"), kSilencePhoneId}));
  EXPECT_EQ(t.frames, (Ids{6, 7, 6, 6}));
  EXPECT_EQ(t.labels, (Labels{"sil", "HH", "AH0", "sil"}));
  EXPECT_EQ(t.total_frames, 25);
}

TEST(PhoneTrack, GapsBecomeSilenceSegments) {
  // Gaps before B, between B and AA1, and after AA1.
  const PhoneTrack t = phone_track(phones_only({{0.05, 0.1, "b"}, {0.21, 0.3, "aa1"}}), 30, 0.016, "g.TextGrid");
  EXPECT_EQ(t.ids, (Ids{1, phone_id("B"), 1, phone_id("AA1"), 1}));
  EXPECT_EQ(t.frames, (Ids{3, 3, 7, 6, 11}));  // boundaries 3, 6, 13, 19, 30
  EXPECT_EQ(t.labels, (Labels{"sil", "b", "sil", "aa1", "sil"}));
}

TEST(PhoneTrack, AdjacentSilencesMergeWhateverTheirLabels) {
  const PhoneTrack t = phone_track(
      phones_only({{0.0, 0.1, "sil"}, {0.1, 0.17, "sp"}, {0.17, 0.25, "B"}, {0.25, 0.3, "spn"}}), 20, 0.016, "m");
  EXPECT_EQ(t.ids, (Ids{1, phone_id("B"), 1}));
  EXPECT_EQ(t.frames, (Ids{11, 5, 4}));  // round(10.625) = 11, round(15.625) = 16, then to 20
  // A silence of 0 frames (here the 1 ms gap before S) is dropped, not kept as an empty segment.
  const PhoneTrack u = phone_track(phones_only({{0.001, 0.1, "S"}}), 10, 0.016, "m");
  EXPECT_EQ(u.ids, (Ids{phone_id("S"), 1}));
  EXPECT_EQ(u.frames, (Ids{6, 4}));
}

TEST(PhoneTrack, BoundariesRoundFromAbsoluteTimesSoTheLengthsSumExactly) {
  // 100 phones of 35 ms (2.1875 frames each): rounding each length would give
  // 2 frames each, 200 in all; rounding the absolute boundaries gives 219.
  std::vector<Interval> phones;
  for (int k = 0; k < 100; ++k) phones.push_back({k * 0.035, (k + 1) * 0.035, k % 2 ? "M" : "AA1"});
  const PhoneTrack t = phone_track(phones_only(phones), 219, 0.016, "r");
  ASSERT_EQ(t.ids.size(), 100u);  // the trailing silence got no frame
  EXPECT_EQ(sum(t.frames), 219);
  std::int64_t boundary = 0;
  for (int k = 0; k < 100; ++k) {
    EXPECT_EQ(boundary, std::llround(k * 0.035 / 0.016)) << k;
    boundary += t.frames[static_cast<std::size_t>(k)];
  }
}

TEST(PhoneTrack, TheLastSegmentIsClippedOrExtendedToTheAudio) {
  // Audio of 10 frames (160 ms): AA1 is clipped, D (after the end) keeps 0 frames.
  const PhoneTrack clipped =
      phone_track(phones_only({{0.0, 0.1, "B"}, {0.1, 0.3, "AA1"}, {0.3, 0.4, "D"}}), 10, 0.016, "c");
  EXPECT_EQ(clipped.ids, (Ids{phone_id("B"), phone_id("AA1"), phone_id("D")}));
  EXPECT_EQ(clipped.frames, (Ids{6, 4, 0}));
  // Audio longer than the phones: a silence to its end.
  const PhoneTrack extended = phone_track(phones_only({{0.0, 0.1, "B"}}), 10, 0.016, "e");
  EXPECT_EQ(extended.ids, (Ids{phone_id("B"), 1}));
  EXPECT_EQ(extended.frames, (Ids{6, 4}));
  // One frame of audio and a silence-only alignment.
  const PhoneTrack one = phone_track(phones_only({{0.0, 0.5, "sil"}}), 1, 0.016, "o");
  EXPECT_EQ(one.ids, (Ids{1}));
  EXPECT_EQ(one.frames, (Ids{1}));
}

TEST(PhoneTrack, BadAlignmentsAreConfigErrorsNamingTheFile) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::string no_phones = content_error([] { phone_track(Alignment{}, 10, 0.016, "x.TextGrid"); });
  EXPECT_EQ(no_phones, "x.TextGrid: the alignment has no phone intervals");
  const std::string unknown = content_error([] {
    phone_track(phones_only({{0.0, 0.1, "B"}, {0.1, 0.2, "AH3"}}), 10, 0.016, "x.TextGrid");
  });
  EXPECT_EQ(unknown,
            "x.TextGrid: phone 1 at 0.1 s: phone label \"AH3\" is not an ARPABET phone (closest: AH0, AH1, AH2)");
  const std::string overlap = content_error([] {
    phone_track(phones_only({{0.0, 0.2, "B"}, {0.1, 0.3, "AA1"}}), 10, 0.016, "x.TextGrid");
  });
  EXPECT_TRUE(contains(overlap, "x.TextGrid: phone 1 \"AA1\" starts at 0.1 s, before phone 0 \"B\" ends at 0.2 s"))
      << overlap;
  EXPECT_TRUE(contains(content_error([] {
                         phone_track(phones_only({{0.2, 0.3, "B"}, {0.0, 0.1, "AA1"}}), 10, 0.016, "x.TextGrid");
                       }),
                       "out of order"));
  EXPECT_TRUE(contains(content_error([] {
                         phone_track(phones_only({{0.0, 0.1, "<pad>"}}), 10, 0.016, "p");
                       }),
                       "padding"));
  EXPECT_TRUE(contains(content_error([&] {
                         phone_track(phones_only({{0.0, nan, "B"}}), 10, 0.016, "n");
                       }),
                       "not both finite"));
  EXPECT_TRUE(contains(content_error([] {
                         phone_track(phones_only({{0.2, 0.1, "B"}}), 10, 0.016, "n");
                       }),
                       "not an interval"));
  EXPECT_TRUE(contains(content_error([] {
                         phone_track(phones_only({{-0.1, 0.1, "B"}}), 10, 0.016, "n");
                       }),
                       "not an interval"));
  EXPECT_TRUE(contains(content_error([] {
                         phone_track(phones_only({{0.0, 0.1, "B"}}), 0, 0.016, "z");
                       }),
                       "total_frames"));
  EXPECT_TRUE(contains(content_error([] { phone_track(phones_only({{0.0, 0.1, "B"}}), 10, 0.0, "z"); }), "frame_s"));
  // Touching within 1 us is not an overlap.
  EXPECT_NO_THROW(phone_track(phones_only({{0.0, 0.1, "B"}, {0.1 - 1e-7, 0.2, "AA1"}}), 10, 0.016, "t"));
}

// ---------------------------------------------------------------------------
// parse_replace, parse_mute

TEST(ContentEdits, ParseReplaceAndMuteNormaliseTheirWords) {
  const ContentEdit r = parse_replace("watch cartoons=read books");
  EXPECT_EQ(r.words, (Labels{"watch", "cartoons"}));
  EXPECT_EQ(r.replacement, (Labels{"read", "books"}));
  EXPECT_FALSE(r.mute);
  const ContentEdit n = parse_replace(" Cartoons, = 2 Books! ");
  EXPECT_EQ(n.words, (Labels{"cartoons"}));
  EXPECT_EQ(n.replacement, (Labels{"two", "books"}));
  const ContentEdit m = parse_mute("Watch CARTOONS.");
  EXPECT_EQ(m.words, (Labels{"watch", "cartoons"}));
  EXPECT_TRUE(m.replacement.empty());
  EXPECT_TRUE(m.mute);
}

TEST(ContentEdits, MalformedSpecsAreConfigErrorsNamingThem) {
  EXPECT_TRUE(contains(content_error([] { parse_replace("watch cartoons"); }), "replace \"watch cartoons\": no '='"));
  EXPECT_TRUE(contains(content_error([] { parse_replace("a=b=c"); }), "more than one '='"));
  EXPECT_EQ(content_error([] { parse_replace("=read books"); }), "replace \"=read books\": no word before '='");
  EXPECT_EQ(content_error([] { parse_replace("watch= "); }), "replace \"watch= \": no word after '='");
  EXPECT_TRUE(contains(content_error([] { parse_replace("!!=x"); }), "no word before '='"));
  EXPECT_TRUE(contains(content_error([] { parse_replace("a\xFF=b"); }), "invalid UTF-8 at byte 1"));
  EXPECT_TRUE(contains(content_error([] { parse_mute("watch=read"); }), "'=' is for a replacement"));
  EXPECT_EQ(content_error([] { parse_mute(" , "); }), "mute \" , \": no word to mute");
  EXPECT_TRUE(contains(content_error([] { parse_mute("\xC3"); }), "invalid UTF-8"));
}

// ---------------------------------------------------------------------------
// apply_edits

// "we watch cartoons today" with made-up times, MFA style: silence intervals
// in both tiers (one between "watch" and "cartoons"), punctuation and case
// in the word labels.
Alignment we_watch_cartoons_today() {
  Alignment a;
  a.words = {{0.0, 0.2, ""},           {0.2, 0.35, "We"},    {0.35, 0.7, "watch"}, {0.7, 0.75, ""},
             {0.75, 1.4, "Cartoons,"}, {1.4, 1.9, "today."}, {1.9, 2.1, ""}};
  a.phones = {{0.0, 0.2, "sil"}, {0.2, 0.27, "W"},   {0.27, 0.35, "IY1"}, {0.35, 0.45, "W"},   {0.45, 0.6, "AA1"},
              {0.6, 0.7, "CH"},  {0.7, 0.75, "sp"},  {0.75, 0.85, "K"},   {0.85, 0.95, "AA0"}, {0.95, 1.0, "R"},
              {1.0, 1.1, "T"},   {1.1, 1.25, "UW1"}, {1.25, 1.32, "N"},   {1.32, 1.4, "Z"},    {1.4, 1.5, "T"},
              {1.5, 1.6, "AH0"}, {1.6, 1.7, "D"},    {1.7, 1.9, "EY1"},   {1.9, 2.1, "sil"}};
  return a;
}

TEST(ContentEdits, LexiconDurationsAreFlitesMeans) {
  EXPECT_FLOAT_EQ(static_cast<float>(lexicon_duration_s("IY1")), 0.126115f);
  EXPECT_FLOAT_EQ(static_cast<float>(lexicon_duration_s("iy0")), 0.126115f);
  EXPECT_FLOAT_EQ(static_cast<float>(lexicon_duration_s("D")), 0.050917f);
  EXPECT_FLOAT_EQ(static_cast<float>(lexicon_duration_s("AH1")), 0.062256f);
  EXPECT_FLOAT_EQ(static_cast<float>(lexicon_duration_s("AH0")), 0.053852f);  // flite's ax
  EXPECT_FLOAT_EQ(static_cast<float>(lexicon_duration_s("sil")), 0.2f);
  for (const std::string& p : phone_labels()) {
    if (p == "<pad>") continue;
    EXPECT_GT(lexicon_duration_s(p), 0.03) << p;
    EXPECT_LT(lexicon_duration_s(p), 0.21) << p;
  }
  EXPECT_THROW(lexicon_duration_s("XX"), ConfigError);
}

TEST(ContentEdits, ReplacingWatchCartoonsByReadBooksFillsExactlyTheOldSpan) {
  const Alignment a = we_watch_cartoons_today();
  const EditResult r = apply_edits(a, {parse_replace("watch cartoons=read books")}, "we.TextGrid");
  ASSERT_EQ(r.spans.size(), 1u);
  EXPECT_EQ(r.spans[0].start_s, 0.35);
  EXPECT_EQ(r.spans[0].end_s, 1.4);
  EXPECT_EQ(r.spans[0].description, "replace \"watch cartoons\" with \"read books\"");

  // g2p's "read" is flite's first lexicon entry, R EH1 D.
  const Labels said = {"R", "EH1", "D", "B", "UH1", "K", "S"};
  ASSERT_EQ(phones_of(g2p("read books")), said);
  const auto& p = r.alignment.phones;
  ASSERT_EQ(p.size(), 3 + said.size() + 5);
  for (std::size_t i = 0; i < 3; ++i) expect_same(p[i], a.phones[i]);            // sil W IY1
  for (std::size_t i = 0; i < 5; ++i) expect_same(p[10 + i], a.phones[14 + i]);  // T AH0 D EY1 sil
  double total = 0.0;
  for (const auto& ph : said) total += lexicon_duration_s(ph);
  double cumulative = 0.0;
  for (std::size_t k = 0; k < said.size(); ++k) {
    const Interval& v = p[3 + k];
    EXPECT_EQ(v.label, said[k]);
    EXPECT_NEAR(v.start_s, 0.35 + 1.05 * cumulative / total, 1e-12) << said[k];
    cumulative += lexicon_duration_s(said[k]);
    EXPECT_NEAR(v.end_s, 0.35 + 1.05 * cumulative / total, 1e-12) << said[k];
    EXPECT_NEAR(v.end_s - v.start_s, 1.05 * lexicon_duration_s(said[k]) / total, 1e-12) << said[k];
    if (k > 0) {
      EXPECT_EQ(v.start_s, p[2 + k].end_s);
    }
  }
  EXPECT_EQ(p[3].start_s, 0.35);
  EXPECT_EQ(p[3 + said.size() - 1].end_s, 1.4);

  const auto& w = r.alignment.words;
  ASSERT_EQ(w.size(), 6u);
  expect_same(w[0], a.words[0]);
  expect_same(w[1], a.words[1]);
  EXPECT_EQ(w[2].label, "read");
  EXPECT_EQ(w[2].start_s, 0.35);
  EXPECT_EQ(w[2].end_s, p[5].end_s);  // after D
  EXPECT_EQ(w[3].label, "books");
  EXPECT_EQ(w[3].start_s, p[6].start_s);
  EXPECT_EQ(w[3].end_s, 1.4);
  expect_same(w[4], a.words[5]);
  expect_same(w[5], a.words[6]);

  // The edited alignment is a valid content input.
  const PhoneTrack t = phone_track(r.alignment, 132, 0.016, "we.TextGrid");
  EXPECT_EQ(sum(t.frames), 132);
}

TEST(ContentEdits, MutingGivesOneSilenceOverTheSpanAndRemovesTheWords) {
  const Alignment a = we_watch_cartoons_today();
  const EditResult r = apply_edits(a, {parse_mute("watch cartoons")}, "we.TextGrid");
  ASSERT_EQ(r.spans.size(), 1u);
  EXPECT_EQ(r.spans[0].description, "mute \"watch cartoons\"");
  const auto& p = r.alignment.phones;
  ASSERT_EQ(p.size(), 3u + 1u + 5u);
  for (std::size_t i = 0; i < 3; ++i) expect_same(p[i], a.phones[i]);
  expect_same(p[3], Interval{0.35, 1.4, "sil"});
  for (std::size_t i = 0; i < 5; ++i) expect_same(p[4 + i], a.phones[14 + i]);
  const auto& w = r.alignment.words;
  ASSERT_EQ(w.size(), 4u);
  expect_same(w[0], a.words[0]);
  expect_same(w[1], a.words[1]);
  expect_same(w[2], a.words[5]);
  expect_same(w[3], a.words[6]);
  // W IY1 then one silence from 0.35 s to T AH0 D EY1 at 1.4 s.
  const PhoneTrack t = phone_track(r.alignment, 132, 0.016, "we.TextGrid");
  EXPECT_EQ(t.ids[3], kSilencePhoneId);
  EXPECT_EQ(t.frames[3], std::llround(1.4 / 0.016) - std::llround(0.35 / 0.016));
}

TEST(ContentEdits, MatchingIgnoresCaseAndPunctuation) {
  const Alignment a = we_watch_cartoons_today();
  const EditResult r = apply_edits(a, {parse_mute("WATCH, cartoons!"), parse_replace("Today=tomorrow")}, "we");
  ASSERT_EQ(r.spans.size(), 2u);
  EXPECT_EQ(r.spans[0].start_s, 0.35);
  EXPECT_EQ(r.spans[0].end_s, 1.4);
  EXPECT_EQ(r.spans[1].start_s, 1.4);
  EXPECT_EQ(r.spans[1].end_s, 1.9);
  // Raw words in a ContentEdit are normalised as well.
  const EditResult raw = apply_edits(a, {ContentEdit{{"Cartoons,"}, {}, true}}, "we");
  EXPECT_EQ(raw.spans[0].start_s, 0.75);
}

TEST(ContentEdits, LabelsAreMatchedWholeAndTheFirstOccurrenceIsTaken) {
  Alignment a;
  a.words = {{0.0, 0.5, "1999"}, {0.5, 0.7, "the"}, {0.7, 0.9, "cat"}, {0.9, 1.0, "the"}, {1.0, 1.3, "cat"}};
  a.phones = {{0.0, 1.3, "AA1"}};
  const EditResult r = apply_edits(a, {parse_mute("the cat"), parse_mute("1999")}, "y");
  EXPECT_EQ(r.spans[0].start_s, 0.5);
  EXPECT_EQ(r.spans[0].end_s, 0.9);
  EXPECT_EQ(r.spans[1].start_s, 0.0);
  EXPECT_EQ(r.spans[1].end_s, 0.5);
  // "ninety nine" is part of the label "1999", not a whole word of the tier.
  EXPECT_TRUE(contains(content_error([&] { apply_edits(a, {parse_mute("ninety nine")}, "y"); }), "never in this order"));
  // A phone that crosses the span's edges keeps its parts outside.
  const auto& p = r.alignment.phones;
  ASSERT_EQ(p.size(), 3u);
  expect_same(p[0], Interval{0.0, 0.5, "sil"});
  expect_same(p[1], Interval{0.5, 0.9, "sil"});
  expect_same(p[2], Interval{0.9, 1.3, "AA1"});
}

TEST(ContentEdits, AMissingPhraseNamesTheClosestWords) {
  const Alignment a = we_watch_cartoons_today();
  const std::string missing =
      content_error([&] { apply_edits(a, {parse_replace("watch cartoonz=read")}, "we.TextGrid"); });
  EXPECT_EQ(missing,
            "we.TextGrid: cannot replace \"watch cartoonz\": the alignment has no word \"cartoonz\" "
            "(closest: cartoons)");
  EXPECT_TRUE(contains(content_error([&] { apply_edits(a, {parse_mute("xylophone")}, "we.TextGrid"); }),
                       "no word \"xylophone\" (no word of it is close)"));
  EXPECT_TRUE(contains(content_error([&] { apply_edits(a, {parse_mute("cartoons watch")}, "we.TextGrid"); }),
                       "we.TextGrid: cannot mute \"cartoons watch\": the alignment has these words, but never"));
}

TEST(ContentEdits, OverlappingEditsAreRefusedNamingBoth) {
  const Alignment a = we_watch_cartoons_today();
  const std::string overlap = content_error([&] {
    apply_edits(a, {parse_replace("watch cartoons=read books"), parse_mute("cartoons today")}, "we.TextGrid");
  });
  EXPECT_EQ(overlap,
            "we.TextGrid: the edits \"watch cartoons\" (0.35-1.4 s) and \"cartoons today\" (0.75-1.9 s) overlap");
  EXPECT_TRUE(contains(content_error([&] {
                         apply_edits(a, {parse_mute("we"), parse_mute("we")}, "we.TextGrid");
                       }),
                       "overlap"));
}

TEST(ContentEdits, MalformedEditsAndTiersAreConfigErrors) {
  const Alignment a = we_watch_cartoons_today();
  EXPECT_TRUE(contains(content_error([&] {
                         apply_edits(a, {ContentEdit{{}, {"x"}, false}}, "we");
                       }),
                       "has no words to find"));
  EXPECT_TRUE(contains(content_error([&] {
                         apply_edits(a, {ContentEdit{{"we"}, {}, false}}, "we");
                       }),
                       "has no replacement words"));
  EXPECT_TRUE(contains(content_error([&] {
                         apply_edits(a, {ContentEdit{{"we"}, {"us"}, true}}, "we");
                       }),
                       "has replacement words"));
  Alignment unsorted = a;
  std::swap(unsorted.words[1], unsorted.words[2]);
  EXPECT_TRUE(contains(content_error([&] { apply_edits(unsorted, {parse_mute("we")}, "we"); }), "out of order"));
  EXPECT_EQ(apply_edits(a, {}, "we").alignment.phones.size(), a.phones.size());
}

}  // namespace
}  // namespace tb

namespace tb {
namespace {

// "bob made my map": bilabials in every word, so every word has a closure.
Alignment bob_made_my_map() {
  Alignment a;
  a.words = {{0.0, 0.2, ""}, {0.2, 0.6, "bob"}, {0.6, 1.0, "made"}, {1.0, 1.3, "my"}, {1.3, 1.8, "map"}, {1.8, 2.0, ""}};
  a.phones = {{0.0, 0.2, "sil"}, {0.2, 0.3, "B"},   {0.3, 0.5, "AA1"}, {0.5, 0.6, "B"}, {0.6, 0.7, "M"},
              {0.7, 0.9, "EY1"}, {0.9, 1.0, "D"},   {1.0, 1.1, "M"},   {1.1, 1.3, "AY1"}, {1.3, 1.4, "M"},
              {1.4, 1.6, "AE1"}, {1.6, 1.8, "P"},   {1.8, 2.0, "sil"}};
  return a;
}

// Muting never adds a closure: the closure events the metrics take from the
// alignment (metrics/closure.h) after muting are those before it minus the
// ones inside the muted span, and the muted span's phones are silence only.
TEST(ContentEdits, MutingNeverForcesAClosureTheAudioDidNotHave) {
  const Alignment before = bob_made_my_map();
  const auto events_before = closure_events_from_alignment(before, 30.0, 60);
  ASSERT_EQ(events_before.size(), 6u);
  for (const std::string phrase : {"made my", "bob", "map", "bob made my map"}) {
    const EditResult r = apply_edits(before, {parse_mute(phrase)}, "b.TextGrid");
    ASSERT_EQ(r.spans.size(), 1u);
    const auto events_after = closure_events_from_alignment(r.alignment, 30.0, 60);
    std::vector<std::int64_t> expected;
    for (auto e : events_before) {
      const double t = e / 30.0;
      if (t < r.spans[0].start_s - 1e-9 || t > r.spans[0].end_s + 1e-9) expected.push_back(e);
    }
    EXPECT_EQ(events_after, expected) << phrase;
    EXPECT_LT(events_after.size(), events_before.size()) << phrase;
    const PhoneTrack track = phone_track(r.alignment, 126, 0.016, "b.TextGrid");
    std::int64_t frame = 0;
    for (std::size_t i = 0; i < track.ids.size(); ++i) {
      const double mid_s = (frame + 0.5 * track.frames[i]) * 0.016;
      if (track.frames[i] > 0 && mid_s > r.spans[0].start_s && mid_s < r.spans[0].end_s) {
        EXPECT_EQ(track.ids[i], phone_id("sil")) << phrase << ": " << track.labels[i];
      }
      frame += track.frames[i];
    }
  }
}

}  // namespace
}  // namespace tb
