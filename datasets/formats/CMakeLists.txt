tb_add_library(tb_formats
  SRCS
    # npy, pickle, inspect
    ndarray.cpp
    npy.cpp
    pickle.cpp
    pickle_machine.cpp  # the opcode interpreter of pickle.cpp and torch_bin.cpp
    inspect.cpp
    # meshes, TextGrid, audio, BIWI .vl, index lists
    mesh.cpp
    textgrid.cpp
    wav.cpp
    vl.cpp
    index_list.cpp
    safetensors.cpp   # checkpoints (Hugging Face's format)
    torch_bin.cpp     # checkpoints (torch.save's zip format, pytorch_model.bin)
    zip.cpp           # the zip archives torch_bin.cpp reads
    # UTF-8, UTF-16 and latin-1, and tokens, for the readers above
    text_encoding.cpp
    text_tokens.cpp
  DEPS tb_core
  PRIVATE_DEPS PkgConfig::SNDFILE PkgConfig::SAMPLERATE)
