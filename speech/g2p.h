#pragma once
// Grapheme to phoneme: ARPABET with stress digits from flite's CMU lexicon
// (Debian's libflite: cmu_lex_init, in_lex, lex_lookup), falling back to
// flite's letter-to-sound rules for words the lexicon lacks.
//
// Phones are written as the synthetic corpus writes them
// (datasets/synth/speech.h): the 39 CMU phones in upper case, flite's "ax"
// written AH, every vowel with a stress digit. flite's lexicon and its
// letter-to-sound rules only know stress 0 and 1 (their phone tables hold no
// "2": CMUdict's secondary stress was folded into 0 when flite compiled the
// lexicon), so digits are 0 or 1; a vowel without a digit (flite's addenda,
// e.g. "in" -> ih n) gets 0, as flite's syllables do.
//
// in_lexicon: whether the phones are a dictionary pronunciation. flite ships a
// PRUNED CMU lexicon: it left out every word that is not a homograph and that
// its letter-to-sound rules pronounce exactly as CMUdict does ("the", "and",
// "experiment"). So a word is in_lexicon when flite's lexicon (or its
// addenda) holds it, or when the rules' phones, stress aside, are one of the
// word's pronunciations in the full CMUdict of Debian's pocketsphinx-en-us
// (kCmuDictPath, read once on first need; without that file only flite's
// lexicon counts). false: the rules guessed ("zzyzx", or a word the
// dictionary says otherwise) - `talkbench g2p` marks it with *.
//
// Words: pronounce() takes one word of normalise_text (speech/text_norm.h):
//   - clitics as flite splits them: "'s" "'ll" "'ve" "'d" at the end are a
//     word of their own for flite; here the word stays one ("john's") and the
//     clitic's phones follow the base's: 's is AH0 Z after S Z SH ZH CH JH,
//     S after P T K F TH HH, else Z; 'll 've 'd get AH0 before them after a
//     consonant ("it'll" IH1 T AH0 L); any other apostrophe is dropped before
//     the look-up ("don't" as "dont", as flite does);
//   - homographs: flite's synthesis picks an entry by its part-of-speech
//     tagger; pronounce() has no context and takes the lexicon's first entry
//     ("lives" L AY1 V Z where flite's tagger may say L IH1 V Z).
// g2p() adds flite's post-lexical rule across words: "the" before a word
// that starts with a vowel is DH IY0 (flite's the_iy_ax), so its phones match
// what flite says in synthesis (tests/speech/g2p_test.cpp checks this over
// every sentence of synth_sentences()). flite also reads a sentence-final or
// punctuated article "a" as EY; g2p() keeps AH0 (punctuation is gone by then);
// a spelled letter ("u.s.a.") "a" is EY1.
//
// Empty input: g2p() of a text with no word returns an empty list (so a
// caller may skip it); g2p_nonempty() is for callers that need phones and
// throws instead. pronounce() throws ConfigError on a word that is not
// normalised (empty, upper case, characters other than a-z and apostrophes,
// an apostrophe first, last or doubled, more than 100 characters).
//
// Thread safety: every flite call holds flite_mutex() (datasets/synth/speech.h),
// the same lock synthesis holds, so g2p and pronounce may be called from any
// number of threads at once, also while another thread synthesises.
//
// Example: g2p("Bob's 2 maps") gives
//   bob's  B AA1 B Z        (in_lexicon true: flite's rules, CMUdict's phones)
//   two    T UW1            (in_lexicon true)
//   maps   M AE1 P S
// and pronounce("experiment") gives IH0 K S P EH1 R AH0 M AH0 N T.

#include <string>
#include <string_view>
#include <vector>

namespace tb {

// The full CMUdict (no stress) that pocketsphinx-en-us installs.
inline constexpr const char* kCmuDictPath = "/usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict";

struct Pronunciation {
  std::string word;                 // as normalise_text writes it
  std::vector<std::string> phones;  // ARPABET, upper case, stress digit on vowels; never empty
  bool in_lexicon = true;           // false: guessed by flite's letter-to-sound rules (see above)
};

// normalise_text(text), then each word; "the" before a vowel as DH IY0.
// Throws ConfigError on invalid UTF-8 (as normalise_text).
std::vector<Pronunciation> g2p(std::string_view text);

// One normalised word (see above). Throws ConfigError on a word that is not.
Pronunciation pronounce(std::string_view word);

// g2p(text), but a text without a pronounceable word throws: ConfigError
// ("text: no pronounceable word in \"...\"") when `name` is empty, else a
// FormatError naming it ("a.lab: no pronounceable word in \"...\""); invalid
// UTF-8 likewise (FormatError naming `name`).
std::vector<Pronunciation> g2p_nonempty(std::string_view text, const std::string& name = {});

// Every word's phones in order, one list.
// Example: phones_of(g2p("bob")) == {"B", "AA1", "B"}.
std::vector<std::string> phones_of(const std::vector<Pronunciation>& words);

// True for the 15 CMU vowels (AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW),
// with or without a stress digit. Example: is_arpabet_vowel("ER0"), !is_arpabet_vowel("R").
bool is_arpabet_vowel(std::string_view phone);

// The 39 CMU phones without stress, in CMUdict's order (AA AE AH ... ZH).
const std::vector<std::string>& arpabet_phones();

}  // namespace tb
