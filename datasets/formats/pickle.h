#pragma once
// A safe reader for Python pickles, protocols 0 to 5, and a writer for dicts
// of numpy arrays at protocol 2.
//
// The reader is the pickle interpreter of pickle_machine.h (shared with
// torch_bin.h's reader) with this reader's allow-list; it builds values and
// never executes anything. It accepts dict, list, tuple, set/frozenset (as
// lists), str, bytes, bytearray, int (up to 64 bits), float, bool, None, and
// numpy arrays built by exactly these globals, which numpy and Python emit:
//   numpy.core.multiarray._reconstruct, numpy.ndarray, numpy.dtype,
//   numpy.core.numeric._frombuffer, numpy.core.multiarray.scalar,
//   the same under numpy._core (numpy 2), and _codecs.encode (bytes written by
//   Python 3 at protocol <= 2), and __builtin__.bytes / builtins.bytes called
//   with no arguments (Python 3 writes b'' that way at protocol <= 2, e.g. the
//   data of an empty array).
// Arrays of Python objects (dtype object, as np.save pickles them) become
// their element when 0-d, else a flat list in memory order. Protocol 5
// out-of-band buffers (NEXT_BUFFER, READONLY_BUFFER) are refused: none are
// supplied. A value that would expand past 16 x the input size through shared
// (memoised) references is refused.
// Any other global raises a FormatError that names it (`os.system`,
// `torch._utils._rebuild_tensor_v2`). Python-2 byte strings (protocol 0-2
// STRING/BINSTRING) are decoded as latin-1 text, as numpy's
// `encoding='latin1'` loading does, so FLAME_masks.pkl and VOCAset's pickles
// load. Nesting deeper than 1000 and memo or stack misuse (a STOP with no
// value above its latest MARK too, as Python's unpickler) are FormatErrors.

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "core/digest.h"
#include "datasets/formats/ndarray.h"

namespace tb {

struct PyValue;
using PyList = std::vector<PyValue>;
// Insertion order kept, as Python's dict does.
using PyDict = std::vector<std::pair<PyValue, PyValue>>;

struct PyNone {};
struct PyBytes {
  std::string bytes;
};
struct PyTuple {
  std::vector<PyValue> items;
};

// The special members are defined out of line: with clang and libstdc++ 12,
// implicit ones make std::pair<PyValue, PyValue> instantiate itself while
// incomplete (a compile error in every TU that touches a PyDict).
struct PyValue {
  using Variant = std::variant<PyNone, bool, std::int64_t, double, std::string, PyBytes, PyList, PyTuple, PyDict, NdArray>;
  Variant v;

  PyValue();
  ~PyValue();
  PyValue(const PyValue&);
  PyValue(PyValue&&) noexcept;
  PyValue& operator=(const PyValue&);
  PyValue& operator=(PyValue&&) noexcept;
  // PyValue{x} for any alternative x, as for the aggregate it was.
  template <typename T, typename = std::enable_if_t<!std::is_same_v<std::decay_t<T>, PyValue> &&
                                                    std::is_constructible_v<Variant, T&&>>>
  PyValue(T&& x) : v(std::forward<T>(x)) {}

  bool is_none() const { return std::holds_alternative<PyNone>(v); }
  bool is_dict() const { return std::holds_alternative<PyDict>(v); }
  bool is_list() const { return std::holds_alternative<PyList>(v); }
  bool is_tuple() const { return std::holds_alternative<PyTuple>(v); }
  bool is_array() const { return std::holds_alternative<NdArray>(v); }
  bool is_str() const { return std::holds_alternative<std::string>(v); }
  bool is_int() const { return std::holds_alternative<std::int64_t>(v); }

  // Typed access; each throws FormatError("expected a dict, got a list").
  const PyDict& dict() const;
  const PyList& list() const;
  const NdArray& array() const;
  const std::string& str() const;
  std::int64_t integer() const;
  double number() const;  // int or float

  // The value under a str (or bytes) key of a dict; nullptr when absent.
  const PyValue* find(std::string_view key) const;
  // Throws FormatError naming the key when absent.
  const PyValue& at(std::string_view key) const;
  // A dict key as text (str, bytes, int); throws FormatError otherwise.
  std::string key_string() const;
  // "dict", "list", "ndarray", ...
  const char* type_name() const;
};

struct Pickle {
  int protocol = 0;  // from PROTO, 0 when absent (protocols 0 and 1)
  PyValue value;
};

// Throws FormatError naming the file, the byte offset and what was wrong.
Pickle read_pickle(const std::filesystem::path& path, FileDigest* digest = nullptr);
// `name` is used in error messages in place of a file name.
Pickle parse_pickle(std::string_view bytes, const std::string& name);

// Writes {key: array} at protocol 2, the way numpy arrays pickle under Python
// 3 (`numpy.core.multiarray._reconstruct`, `_codecs.encode` for the bytes), so
// that Python's pickle.load reads it back. Keys keep the given order.
void write_pickle_arrays(const std::filesystem::path& path,
                         const std::vector<std::pair<std::string, NdArray>>& arrays);
// Serialises any PyValue made of dicts, lists, tuples, str, int, float, bool,
// None and arrays at protocol 2.
std::string pickle_dumps(const PyValue& value);
void write_pickle(const std::filesystem::path& path, const PyValue& value);

}  // namespace tb
