#pragma once
// The phone vocabulary of the phoneme encoder's embedding (DESIGN.md section 7).
//
//   id 0        <pad>  padding of a batch (never a phone of a track)
//   id 1        <sil>  silence: every label is_silence() accepts (core/alignment.h:
//                      "", "sil", "sp", "spn", "<eps>", "<sil>", "<unk>", any case),
//                      so out-of-vocabulary "spn" shares the silence id
//   ids 2..70   the 39 CMU phones of arpabet_phones() (speech/g2p.h) in that order
//               (AA AE AH AO AW AY B CH D DH EH ...): a consonant takes one id, a
//               vowel three, for stress 0, 1 and 2 ("AA0" 2, "AA1" 3, "AA2" 4,
//               "AE0" 5, ..., "AY2" 19, "B" 20, "CH" 21, ..., "ZH" 70)
// 24 consonants and 15 vowels give 2 + 24 + 3 * 15 = 71 ids (computed from the
// phone list, not assumed).
//
// Labels are ARPABET, case-insensitive ("aa1" == "AA1"). A vowel without a
// stress digit ("AA") takes its stress-1 id. "<pad>" maps to 0 so that
// phone_id(phone_label(i)) == i for every id. Anything else is refused: IPA
// ("ə"), a label that is not a CMU phone ("XX"), a stress digit other than 0-2
// ("AH3"), a digit on a consonant ("B1"), spaces around a phone ("AA1 ";
// a silence label may have them, as is_silence allows).
//
// Example: phone_id("sil") == 1, phone_id("aa") == phone_id("AA1") == 3,
// phone_label(3) == "AA1", phone_label(phone_id("b")) == "B".

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace tb {

inline constexpr std::int64_t kPadPhoneId = 0;
inline constexpr std::int64_t kSilencePhoneId = 1;

// The number of ids (71).
int phone_vocabulary_size();

// The id of an ARPABET label (see above). Throws ConfigError naming the label
// and the closest valid labels: `phone label "AH3" is not an ARPABET phone
// (closest: AH0, AH1, AH2)`.
std::int64_t phone_id(std::string_view label);

// The canonical label of an id: "<pad>", "<sil>", "AA1", "B". Throws
// ShapeError on an id outside [0, phone_vocabulary_size()).
std::string phone_label(std::int64_t id);

// Every canonical label; index = id.
const std::vector<std::string>& phone_labels();

}  // namespace tb
