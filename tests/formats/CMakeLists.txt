tb_add_test(formats_tests
  SRCS
    # npy, pickle, inspect
    npy_test.cpp
    pickle_test.cpp
    pickle_machine_test.cpp
    inspect_test.cpp
    # meshes, TextGrid, audio, BIWI .vl, index lists
    mesh_test.cpp
    textgrid_test.cpp
    wav_test.cpp
    vl_test.cpp
    index_list_test.cpp
    safetensors_test.cpp  # checkpoints
    torch_bin_test.cpp    # checkpoints (torch.save)
    zip_test.cpp          # the zip archives of torch.save
    # UTF-8, UTF-16 and latin-1, and tokens
    text_encoding_test.cpp
    text_tokens_test.cpp
    # FIFOs, devices and text beyond its cap, given to every reader
    input_files_test.cpp
  DEPS tb_formats OpenMeshCore)
