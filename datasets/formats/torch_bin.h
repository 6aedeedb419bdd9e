#pragma once
// The tensors of a torch.save file (the zip serialization of torch >= 1.6, as
// Hugging Face's pytorch_model.bin is), read as torch.load(weights_only=True)
// of torch 1.13 reads it, without Python and without running anything.
//
// The file is a zip archive of STORED (uncompressed) entries under one top
// folder <prefix> (the name of the file it was first saved as; "archive" for
// a buffer), which torch aligns to 64 bytes with padding in each local
// header's extra field:
//   <prefix>/data.pkl        a pickle (protocol 2) of the state dict
//   <prefix>/data/<key>      each storage's raw little-endian bytes
//   <prefix>/version         a decimal number ("3\n"; ".data/version" in newer files)
//   <prefix>/byteorder       "little" (newer torch; torch 1.13 writes none)
// The zip archive is read by zip.h (ZIP64 records included). Entries outside
// <prefix> (the first entry's top folder) are ignored, as torch does.
//
// The pickle is interpreted, never executed, by pickle_machine.h (the safe
// pickle reader's interpreter) held to exactly the opcodes of torch 1.13's
// torch/_weights_only_unpickler.py, and to the globals of its allow list that
// a dense state dict uses:
//   collections.OrderedDict, torch._utils._rebuild_tensor_v2 (6 arguments, or
//   7 with None or an empty metadata dict), torch._utils._rebuild_tensor,
//   torch._utils._rebuild_parameter, torch.nn.parameter.Parameter, torch.Size,
//   and the storages torch.{Float,Double,Half,BFloat16,Long,Int,Short,Char,
//   Byte,Bool}Storage (also under torch.cuda: the bytes are read the same).
// Each tensor is _rebuild_tensor_v2(storage, storage_offset, size, stride,
// requires_grad, backward_hooks) of a persistent id
// ('storage', <storage type>, key, location, numel). The rest of torch's list
// (sparse and meta tensors, complex and quantized storages, dtypes, layouts,
// torch.Tensor, tensor classes) is refused naming the global as one this
// reader does not take; any other global (os.system, ...) is refused naming it
// as one torch.load(weights_only=True) refuses too. The state dict must be a
// flat map of str name -> tensor, as Hugging Face writes it: a value that is
// not a tensor (a nested dict such as a training checkpoint's "optimizer", an
// int such as "epoch") is refused naming its key. The attributes an
// nn.Module's state_dict() carries (its "_metadata", set by BUILD) are skipped.
//
// Values: each tensor becomes a C-order NdArray of its shape: "<f4" for
// float32, float16 and bfloat16 (the last two widened exactly), "<f8", "<i8",
// "<i4", "<i2", "|i1", "|u1", "|b1". A contiguous tensor views the file's
// bytes (the NdArray's owner keeps the whole file in memory); a tensor with
// other strides (a transpose saved as is, a column, a stride-0 expand) is
// copied out in C order, as tensor.contiguous() would give it. Tensors that
// share a storage each get their own elements.
//
// Everything is checked, and each violation is a FormatError naming the file
// and then the entry, byte or tensor:
//   the legacy format (torch < 1.6, or _use_new_zipfile_serialization=False),
//     which starts with a pickle, is refused saying how to convert it;
//   the zip, as zip.h checks it: the end records, the central directory and
//     every local header; an entry read that is not STORED (DEFLATE and
//     others) is refused naming the entry and the method; each entry read
//     must match its CRC-32 (a CRC-32 of 0 on a non-empty entry means "not
//     computed", as torch.save with compute_crc32 off writes, and is not
//     checked; torch.load checks none);
//   the archive: a top folder, a data.pkl and a version under it, a byteorder
//     of "little" ("big" is refused: the storages would be big-endian);
//   the pickle: opcodes, globals, argument counts and types, memo keys, the
//     stack, at most 8388608 values (a state dict makes about 25 per tensor);
//   each storage: its data/<key> entry present, numel x item size equal to
//     the entry's size, one type and numel per key;
//   each tensor: sizes and strides non-negative, as many strides as sizes,
//     storage_offset + sum (size_i - 1) stride_i within the storage's numel
//     (for a non-empty tensor), and the bytes copied out (non-contiguous,
//     widened) at most 4 x the file's size + 64 MiB in all.
//
// Example (Python: torch.save({"w": torch.arange(6.).reshape(2, 3).t()}, "m.bin")):
//   const auto sd = read_torch_state_dict("m.bin");
//   sd[0].first == "w";  sd[0].second.shape == {3, 2};  sd[0].second.dtype == "<f4"
//   sd[0].second.to_vector<float>() == {0, 3, 1, 4, 2, 5}

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "datasets/formats/ndarray.h"

namespace tb {

// The state dict's tensors in the pickle's order (the dict's insertion
// order). Throws IoError when the file cannot be read, FormatError as above.
std::vector<std::pair<std::string, NdArray>> read_torch_state_dict(const std::filesystem::path& path);

// The same from the file's bytes (`name` stands for the file in messages;
// fuzzed). The arrays that view the bytes keep them alive.
std::vector<std::pair<std::string, NdArray>> parse_torch_state_dict(std::string bytes, const std::string& name);

}  // namespace tb
