# libFuzzer targets, one per reader. Configure with clang and -DTB_FUZZ=ON:
#   CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DTB_FUZZ=ON
#   cmake --build build-fuzz --target fuzz_npy && scripts/fuzz.sh npy 60
function(tb_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SRCS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  tb_target_flags(${name})
endfunction()

# npy and the safe pickle reader
tb_add_fuzzer(fuzz_npy SRCS fuzz_npy.cpp DEPS tb_formats)
tb_add_fuzzer(fuzz_pickle SRCS fuzz_pickle.cpp DEPS tb_formats)
# meshes (PLY and OBJ), TextGrid, audio, BIWI .vl, index lists
tb_add_fuzzer(fuzz_mesh SRCS fuzz_mesh.cpp DEPS tb_formats)
tb_add_fuzzer(fuzz_textgrid SRCS fuzz_textgrid.cpp DEPS tb_formats)
tb_add_fuzzer(fuzz_wav SRCS fuzz_wav.cpp DEPS tb_formats)
tb_add_fuzzer(fuzz_wav_info SRCS fuzz_wav_info.cpp DEPS tb_formats)
tb_add_fuzzer(fuzz_vl SRCS fuzz_vl.cpp DEPS tb_formats)
tb_add_fuzzer(fuzz_index_list SRCS fuzz_index_list.cpp DEPS tb_formats)
tb_add_fuzzer(fuzz_safetensors SRCS fuzz_safetensors.cpp DEPS tb_formats)
tb_add_fuzzer(fuzz_torch_bin SRCS fuzz_torch_bin.cpp DEPS tb_formats)
# the text front end (normalisation and g2p)
tb_add_fuzzer(fuzz_text SRCS fuzz_text.cpp DEPS tb_speech)
