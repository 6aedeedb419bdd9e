#include "speech/g2p.h"

#include <algorithm>
#include <set>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/alignment.h"
#include "core/error.h"
#include "core/strings.h"
#include "datasets/synth/speech.h"
#include "runners/commands.h"
#include "speech/text_norm.h"
#include "tests/support/test_support.h"

namespace tb {
namespace {

using Phones = std::vector<std::string>;

std::vector<std::string> words_of(const std::vector<Pronunciation>& p) {
  std::vector<std::string> out;
  for (const auto& w : p) out.push_back(w.word);
  return out;
}

// The non-silence phone labels and the word labels flite's synthesis writes.
Phones synth_phones(const Speech& s) {
  Phones out;
  for (const auto& p : s.alignment.phones) {
    if (!is_silence(p.label)) out.push_back(p.label);
  }
  return out;
}
std::vector<std::string> synth_words(const Speech& s) {
  std::vector<std::string> out;
  for (const auto& w : s.alignment.words) out.push_back(w.label);
  return out;
}

// Each phone one of the 39, a stress digit 0 or 1 exactly on vowels.
void expect_cmu_phones(const Phones& phones, const std::string& where) {
  const auto& set = arpabet_phones();
  for (const auto& p : phones) {
    std::string base = p;
    if (is_arpabet_vowel(p)) {
      ASSERT_EQ(p.size(), base.size()) << where;
      ASSERT_TRUE(p.back() == '0' || p.back() == '1') << p << " in " << where;
      base.pop_back();
    }
    EXPECT_NE(std::find(set.begin(), set.end(), base), set.end()) << p << " in " << where;
  }
}

TEST(G2p, PhoneInventoryIsCmus39) {
  const auto& set = arpabet_phones();
  EXPECT_EQ(set.size(), 39u);
  EXPECT_EQ(std::set<std::string>(set.begin(), set.end()).size(), 39u);
  int vowels = 0;
  for (const auto& p : set) vowels += is_arpabet_vowel(p) ? 1 : 0;
  EXPECT_EQ(vowels, 15);
  EXPECT_TRUE(is_arpabet_vowel("ER0"));
  EXPECT_TRUE(is_arpabet_vowel("AH"));
  EXPECT_FALSE(is_arpabet_vowel("R"));
  EXPECT_FALSE(is_arpabet_vowel("AX"));  // flite's ax is written AH
}

TEST(G2p, LexiconWordsAndLetterToSoundWords) {
  const Pronunciation bob = pronounce("bob");
  EXPECT_EQ(bob.phones, (Phones{"B", "AA1", "B"}));
  // flite's lexicon is pruned of the words its rules get right: "experiment"
  // and "the" come from the rules and are CMUdict's pronunciations, so they
  // count as in the lexicon where pocketsphinx's full CMUdict is there.
  const bool full_dict = std::filesystem::is_regular_file(kCmuDictPath);
  const Pronunciation exp = pronounce("experiment");
  EXPECT_EQ(exp.phones, (Phones{"IH0", "K", "S", "P", "EH1", "R", "AH0", "M", "AH0", "N", "T"}));
  EXPECT_EQ(exp.in_lexicon, full_dict);
  const Pronunciation the = pronounce("the");
  EXPECT_EQ(the.phones, (Phones{"DH", "AH0"}));
  EXPECT_EQ(the.in_lexicon, full_dict);
  EXPECT_EQ(pronounce("smith").in_lexicon, full_dict);
  // In the lexicon proper (or its addenda, whose vowels carry no digit: 0).
  EXPECT_TRUE(pronounce("a").in_lexicon);
  EXPECT_EQ(pronounce("a").phones, (Phones{"AH0"}));
  EXPECT_TRUE(pronounce("project").in_lexicon);
  EXPECT_EQ(pronounce("project").phones, (Phones{"P", "R", "AA1", "JH", "EH0", "K", "T"}));
  EXPECT_TRUE(pronounce("in").in_lexicon);
  EXPECT_EQ(pronounce("in").phones, (Phones{"IH0", "N"}));
  EXPECT_EQ(pronounce("to").phones, (Phones{"T", "AH0"}));
  // A made-up word: the rules guess.
  const Pronunciation z = pronounce("zzyzx");
  EXPECT_FALSE(z.in_lexicon);
  EXPECT_FALSE(z.phones.empty());
  expect_cmu_phones(z.phones, "zzyzx");
}

TEST(G2p, HeaderExample) {
  const auto p = g2p("Bob's 2 maps");
  ASSERT_EQ(words_of(p), (std::vector<std::string>{"bob's", "two", "maps"}));
  EXPECT_EQ(p[0].phones, (Phones{"B", "AA1", "B", "Z"}));
  EXPECT_EQ(p[1].phones, (Phones{"T", "UW1"}));
  EXPECT_EQ(p[2].phones, (Phones{"M", "AE1", "P", "S"}));
  EXPECT_EQ(phones_of(g2p("bob")), (Phones{"B", "AA1", "B"}));
}

// The strong test: the phones flite's lexicon gives, with flite's two
// post-lexical rules (cmu_postlex: "the" before a vowel is DH IY0; "'s" is
// voiced after the word), are exactly the phones flite's synthesis puts into
// the synthetic corpus's alignment, for every built-in sentence; the words
// are its word tier. No sentence needs an exception: none holds a homograph
// that flite's part-of-speech tagger reads otherwise (see
// HomographsTakeTheLexiconsFirstEntry).
TEST(G2p, EverySynthSentenceMatchesFlitesSynthesis) {
  int the_before_vowel = 0, possessives = 0;
  for (const auto& sentence : synth_sentences()) {
    const Speech s = synthesize_speech(sentence, 0);
    const auto p = g2p(sentence);
    EXPECT_EQ(phones_of(p), synth_phones(s)) << sentence;
    EXPECT_EQ(words_of(p), synth_words(s)) << sentence;
    expect_cmu_phones(phones_of(p), sentence);
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p[i].word == "the" && p[i].phones[1] == "IY0") ++the_before_vowel;
      if (p[i].word.ends_with("'s")) ++possessives;
    }
  }
  // The rules were exercised: "the afternoon", "the empty", ...; "experiment's", "mother's".
  EXPECT_GE(the_before_vowel, 8);
  EXPECT_EQ(possessives, 2);
}

TEST(G2p, PostLexicalRulesAsFliteSaysThem) {
  EXPECT_EQ(g2p("the apple")[0].phones, (Phones{"DH", "IY0"}));
  EXPECT_EQ(g2p("the cat")[0].phones, (Phones{"DH", "AH0"}));
  EXPECT_EQ(g2p("the")[0].phones, (Phones{"DH", "AH0"}));     // nothing follows
  EXPECT_EQ(pronounce("the").phones, (Phones{"DH", "AH0"}));  // one word: no context
  // "'s": AH0 Z after a sibilant, S after a voiceless consonant, else Z.
  const std::string text = "the cat's bush's judge's dog's cliff's path's apple's";
  const auto p = g2p(text);
  ASSERT_EQ(p.size(), 8u);
  EXPECT_EQ(p[1].phones, (Phones{"K", "AE1", "T", "S"}));
  EXPECT_EQ(p[2].phones, (Phones{"B", "UH1", "SH", "AH0", "Z"}));
  EXPECT_EQ(p[3].phones, (Phones{"JH", "AH1", "JH", "AH0", "Z"}));
  EXPECT_EQ(p[4].phones.back(), "Z");
  EXPECT_EQ(p[5].phones.back(), "S");
  EXPECT_EQ(p[6].phones.back(), "S");
  EXPECT_EQ(p[7].phones.back(), "Z");
  const Speech s = synthesize_speech(text, 1);
  EXPECT_EQ(phones_of(p), synth_phones(s));
  EXPECT_EQ(words_of(p), synth_words(s));
}

// flite splits 'll 've 'd off too (AH0 before them after a consonant) and
// drops any other apostrophe ("don't" is looked up as "dont"). The phones
// match synthesis; the word tier differs where flite drops the apostrophe:
// its word is "dont", ours keeps "don't" (an MFA dictionary's spelling).
TEST(G2p, ContractionsAsFliteSaysThem) {
  const std::string text = "it'll you'll we've i'd don't isn't";
  const auto p = g2p(text);
  EXPECT_EQ(words_of(p), (std::vector<std::string>{"it'll", "you'll", "we've", "i'd", "don't", "isn't"}));
  EXPECT_EQ(p[0].phones, (Phones{"IH1", "T", "AH0", "L"}));
  EXPECT_EQ(p[1].phones, (Phones{"Y", "UW1", "L"}));
  EXPECT_EQ(p[4].phones, pronounce("dont").phones);
  const Speech s = synthesize_speech(text, 0);
  EXPECT_EQ(phones_of(p), synth_phones(s));
  EXPECT_EQ(synth_words(s), (std::vector<std::string>{"it'll", "you'll", "we've", "i'd", "dont", "isnt"}));
}

// Where g2p and flite's synthesis differ, by design: flite's tagger picks a
// homograph's entry by part of speech; pronounce() has no sentence and takes
// the lexicon's first entry.
TEST(G2p, HomographsTakeTheLexiconsFirstEntry) {
  EXPECT_EQ(pronounce("lives").phones, (Phones{"L", "AY1", "V", "Z"}));
  const Speech s = synthesize_speech("she lives in boston", 0);
  const Phones said = synth_phones(s);
  const Phones ours = phones_of(g2p("she lives in boston"));
  ASSERT_EQ(said.size(), ours.size());
  std::vector<std::size_t> differ;
  for (std::size_t i = 0; i < said.size(); ++i) {
    if (said[i] != ours[i]) differ.push_back(i);
  }
  ASSERT_EQ(differ.size(), 1u);  // only the vowel of "lives": flite's tagger says verb, L IH1 V Z
  EXPECT_EQ(ours[differ[0]], "AY1");
  EXPECT_EQ(said[differ[0]], "IH1");
}

TEST(G2p, NormalisationComesFirst) {
  const auto p = g2p("Dr. Smith paid $5.50 in 1999, e.g.");
  EXPECT_EQ(join(words_of(p), " "), "doctor smith paid five dollars fifty cents in nineteen ninety nine for example");
  for (const auto& w : p) {
    EXPECT_FALSE(w.phones.empty()) << w.word;
    expect_cmu_phones(w.phones, w.word);
  }
  // A spelled letter says its name.
  const auto usa = g2p("the U.S.A.");
  ASSERT_EQ(usa.size(), 4u);
  EXPECT_EQ(usa[0].phones, (Phones{"DH", "AH0"}));  // "u" starts with Y, a consonant
  EXPECT_EQ(usa[3].phones, (Phones{"EY1"}));
  EXPECT_EQ(g2p("a cat")[0].phones, (Phones{"AH0"}));
  const auto possessive = g2p("U.S.A.\xE2\x80\x99s");  // U+2019
  ASSERT_EQ(possessive.size(), 3u);
  EXPECT_EQ(possessive[2].word, "a's");
  EXPECT_EQ(possessive[2].phones, (Phones{"EY1", "Z"}));
}

TEST(G2p, EveryLetterAndManyWordsGiveCmuPhones) {
  std::string text;
  for (char c = 'a'; c <= 'z'; ++c) {
    const Pronunciation p = pronounce(std::string(1, c));
    EXPECT_FALSE(p.phones.empty()) << c;
    expect_cmu_phones(p.phones, std::string(1, c));
  }
  for (const auto& w : {"hh", "mmm", "qwrtp", "xxxxxxxxxxxxxxxxxxxx", "aaaaaaaa", "rhythm", "tsk", "llanfair",
                        "supercalifragilisticexpialidocious", "o'clock", "rock'n'roll's"}) {
    const Pronunciation p = pronounce(w);
    EXPECT_FALSE(p.phones.empty()) << w;
    expect_cmu_phones(p.phones, w);
  }
}

TEST(G2p, EmptyTextsAndBadWords) {
  EXPECT_TRUE(g2p("").empty());
  EXPECT_TRUE(g2p("  ... !!! -- ").empty());
  EXPECT_TRUE(phones_of(g2p("")).empty());
  try {
    g2p_nonempty(" ?! ");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "text: no pronounceable word in \" ?! \"");
  }
  try {
    g2p_nonempty("", "ESD 0011_000001");
    FAIL() << "no error";
  } catch (const FormatError& e) {
    EXPECT_EQ(std::string(e.what()), "ESD 0011_000001: no pronounceable word in \"\"");
  }
  EXPECT_THROW(g2p_nonempty("ok \xFF", "a.lab"), FormatError);
  EXPECT_THROW(g2p("ok \xFF"), ConfigError);
  EXPECT_EQ(g2p_nonempty("hi").size(), 1u);
  for (const std::string& bad :
       std::vector<std::string>{"", "Bob", "a-b", "'s", "bob'", "a''b", "caf\xC3\xA9", "x1", std::string(101, 'a')}) {
    EXPECT_THROW(pronounce(bad), ConfigError) << printable_utf8(bad);
  }
  EXPECT_NO_THROW(pronounce(std::string(100, 'a')));
}

// The aligner calls g2p from two threads; synthesis may run beside them. All
// share flite's one lock: the results equal one thread's.
TEST(G2p, ConcurrentCallsGiveTheSameResults) {
  const auto& sentences = synth_sentences();
  std::vector<Phones> expected;
  for (const auto& s : sentences) expected.push_back(phones_of(g2p(s)));
  const Speech reference = synthesize_speech(sentences[1], 0);
  std::vector<int> mismatches(2, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 10; ++round) {
        for (std::size_t i = 0; i < sentences.size(); ++i) {
          if (phones_of(g2p(sentences[i])) != expected[i]) ++mismatches[static_cast<std::size_t>(t)];
        }
      }
    });
  }
  bool same_audio = true;
  for (int k = 0; k < 3; ++k) same_audio = same_audio && synthesize_speech(sentences[1], 0).pcm16 == reference.pcm16;
  for (auto& th : threads) th.join();
  EXPECT_EQ(mismatches[0], 0);
  EXPECT_EQ(mismatches[1], 0);
  EXPECT_TRUE(same_audio) << "synthesis beside g2p is still deterministic";
}

// --- talkbench g2p -----------------------------------------------------------

struct G2pRun {
  int code = -1;
  std::string out, err;
};
G2pRun talkbench(const std::vector<std::string>& argv) {
  G2pRun r;
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  r.code = run_main(argv);
  r.out = ::testing::internal::GetCapturedStdout();
  r.err = ::testing::internal::GetCapturedStderr();
  return r;
}

TEST(G2pCommand, PrintsOneWordPerLine) {
  const G2pRun r = talkbench({"g2p", "Bob's 2 maps, the experiment: zzyzx."});
  ASSERT_EQ(r.code, 0) << r.err;
  // * marks a word whose phones the rules guessed (not a dictionary
  // pronunciation); with pocketsphinx's full CMUdict absent, every word
  // flite pruned from its lexicon is marked too.
  const std::string pruned = std::filesystem::is_regular_file(kCmuDictPath) ? "" : "  *";
  EXPECT_EQ(r.out, "bob's       B AA1 B Z" + pruned + "\n" +
                       "two         T UW1\n"
                       "maps        M AE1 P S" + pruned + "\n" +
                       "the         DH IY0" + pruned + "\n" +
                       "experiment  IH0 K S P EH1 R AH0 M AH0 N T" + pruned + "\n" +
                       "zzyzx       Z IH0 Z K S  *\n");
  EXPECT_EQ(r.err, "");
}

TEST(G2pCommand, JsonForTools) {
  const G2pRun r = talkbench({"g2p", "--json", "Mr. Brown's 1st map"});
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["text"], "Mr. Brown's 1st map");
  EXPECT_EQ(j["normalised"], "mister brown's first map");
  ASSERT_EQ(j["words"].size(), 4u);
  EXPECT_EQ(j["words"][1]["word"], "brown's");
  EXPECT_EQ(j["words"][1]["phones"].get<Phones>(), (Phones{"B", "R", "AW1", "N", "Z"}));
  const auto p = g2p("Mr. Brown's 1st map");
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_EQ(j["words"][i]["in_lexicon"].get<bool>(), p[i].in_lexicon);
    EXPECT_EQ(j["words"][i]["phones"].get<Phones>(), p[i].phones);
  }
  EXPECT_EQ(j["phones"].get<Phones>(), phones_of(p));
}

TEST(G2pCommand, ReadsAFile) {
  testing::TempDir dir;
  testing::write_bytes(dir / "t.txt",
                       "the \xE2\x80\x9C"
                       "apple\xE2\x80\x9D\n");
  const G2pRun r = talkbench({"g2p", "--file", (dir / "t.txt").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string pruned = std::filesystem::is_regular_file(kCmuDictPath) ? "" : "  *";
  EXPECT_EQ(r.out, "the    DH IY0" + pruned + "\napple  AE1 P AH0 L" + pruned + "\n");
  testing::write_bytes(dir / "bad.txt", "ok \xC3");
  const G2pRun bad = talkbench({"g2p", "--file", (dir / "bad.txt").string()});
  EXPECT_EQ(bad.code, 1);
  EXPECT_EQ(bad.err, "talkbench: " + (dir / "bad.txt").string() + ": byte 3: invalid UTF-8 in \"ok \\xC3\"\n");
  const G2pRun missing = talkbench({"g2p", "--file", (dir / "none.txt").string()});
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.err.find("none.txt"), std::string::npos) << missing.err;
}

TEST(G2pCommand, UsageAndUserErrors) {
  const G2pRun help = talkbench({"g2p", "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_EQ(help.out.rfind("usage: talkbench g2p [TEXT] [options]", 0), 0u) << help.out;
  EXPECT_NE(help.out.find("letter-to-sound"), std::string::npos);
  for (const std::vector<std::string>& argv :
       {std::vector<std::string>{"g2p"}, {"g2p", "--jsn", "x"}, {"g2p", "a", "b"}, {"g2p", "x", "--file", "y"},
        {"g2p", ""}, {"g2p", "--file", ""}}) {
    const G2pRun r = talkbench(argv);
    EXPECT_EQ(r.code, 2) << join(argv, " ");
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  for (const std::string& text : {std::string(" "), std::string("?!"), std::string("x \xFF")}) {
    const G2pRun r = talkbench({"g2p", text});
    EXPECT_EQ(r.code, 1) << printable_utf8(text);
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(r.err.rfind("talkbench: text: ", 0), 0u) << r.err;
    EXPECT_EQ(r.out, "");
  }
}

}  // namespace
}  // namespace tb
