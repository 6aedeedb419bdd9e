#pragma once
// The facts of each dataset family, in one table that every layer reads:
// loaders (frame rates, units, vertex counts), adapters (the rate and units
// of a peer's files), the scorer (the paper's scale, millimetres per unit)
// and the paper's tables (which family a layout belongs to).
//
// | family  | layouts                    | fps (on disk) | vertices | units | scale | mm/unit | mask levels    |
// |---------|----------------------------|---------------|----------|-------|-------|---------|----------------|
// | vocaset | vocaset, vocaset-original  | 30 (60)       | 5023     | m     | 100   | 1000    | 0.5, 1.5       |
// | biwi    | biwi, biwi-raw             | 25 (25)       | 23370    | biwi  | 1     | unknown | 0.5, 1, 2, 4   |
//
// A family's name is also the layout of its processed release, the one that
// demo and ablate write synthetically. Its mask levels are the paper's
// Stage II weighting-mask weights (metrics/weight_masks.h).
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
  std::string paper_name;            // as the paper writes it: "VOCAset", "BIWI"
  std::vector<double> mask_levels;   // the weighting mask's default levels
};

// Every family, in the order above.
const std::vector<DatasetFamily>& dataset_families();
// The family of a layout name; nullptr for audio-only layouts (esd, ljspeech).
const DatasetFamily* family_of_layout(std::string_view layout);
// The family of a name ("vocaset", "biwi"); throws ConfigError naming the
// known ones otherwise.
const DatasetFamily& find_family(std::string_view name);
// Whether `name` is a family's name (and so its processed layout).
bool is_family_name(std::string_view name);
// The family names joined for a message: "vocaset or biwi".
std::string family_names_or();
// The weighting mask's default levels for a layout: its family's, or
// `otherwise` for a layout of no family (or an empty name).
std::vector<double> family_mask_levels(std::string_view layout, const std::vector<double>& otherwise);

}  // namespace tb
