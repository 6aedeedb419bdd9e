#pragma once
// The facts of each dataset family, in one table that every layer reads:
// loaders (frame rates, units, vertex counts), adapters (the rate and units
// of a peer's files), the scorer (the paper's scale, millimetres per unit)
// and the paper's tables (which family a layout belongs to).
//
// | family  | layouts                    | fps (on disk) | vertices | units | scale | mm/unit |
// |---------|----------------------------|---------------|----------|-------|-------|---------|
// | vocaset | vocaset, vocaset-original  | 30 (60)       | 5023     | m     | 100   | 1000    |
// | biwi    | biwi, biwi-raw             | 25 (25)       | 23370    | biwi  | 1     | unknown |
//
// VOCAset is in metres; the paper scales it by 100 ("so that consistent
// training parameters can be used for both datasets"), so its d_ver etc. are
// in cm. BIWI is in the release's own normalised units ("biwi"); the paper
// does not scale it and no millimetre factor is known, so *_mm metrics on
// BIWI are reported in those units and say so.
//
// Example: family_of_layout("vocaset-original")->scale == 100;
// family_of_layout("esd") == nullptr; find_family("biwi").units == "biwi".

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace tb {

struct DatasetFamily {
  std::string name;                  // "vocaset", "biwi"
  std::vector<std::string> layouts;  // layout names of this family (datasets/dataset.h)
  double fps = 0.0;                  // frame rate of loaded sequences by default
  double native_fps = 0.0;           // frame rate on disk
  std::int64_t vertices = 0;         // per frame
  std::string units;                 // vertex units, never empty
  double scale = 1.0;                // the paper metrics' factor (d_ver, d_lmk, d_sigma, d_close_k)
  double mm_per_unit = 0.0;          // millimetres per unit; 0 = unknown
};

// Every family, in the order above.
const std::vector<DatasetFamily>& dataset_families();
// The family of a layout name; nullptr for audio-only layouts (esd, ljspeech).
const DatasetFamily* family_of_layout(std::string_view layout);
// The family of a name ("vocaset", "biwi"); throws ConfigError naming the
// known ones otherwise.
const DatasetFamily& find_family(std::string_view name);

}  // namespace tb
