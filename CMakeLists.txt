cmake_minimum_required(VERSION 3.25)
# VTK's CMake config needs the C language enabled.
project(talkbench VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set_property(GLOBAL PROPERTY GLOBAL_DEPENDS_NO_CYCLES ON)

option(TB_WERROR "Treat warnings as errors" OFF)
option(TB_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(TB_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(TB_BUILD_TESTS "Build the GoogleTest binaries" ON)
option(TB_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(TB_BUILD_MODEL "Build the libtorch model layer (loaded on demand)" ON)
# Unity builds: each target's sources compiled in batches of a few, so that
# the headers (fmt, nlohmann/json, GoogleTest, libtorch) are parsed and their
# templates instantiated once per batch instead of once per file. About half
# the CPU time of a clean build; OFF checks that each file compiles alone.
option(TB_UNITY_BUILD "Compile each target's sources in batches (CMake's unity builds)" ON)

find_program(TB_CCACHE ccache)
if(TB_CCACHE)
  set(CMAKE_C_COMPILER_LAUNCHER ${TB_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${TB_CCACHE})
endif()
find_program(TB_LLD ld.lld)
if(TB_LLD)
  add_link_options(-fuse-ld=lld)
endif()

if(TB_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TB_FUZZ needs clang (CC=clang-14 CXX=clang++-14)")
  endif()
  # Coverage instrumentation for everything the fuzz targets link.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  set(TB_BUILD_TESTS OFF)
  set(TB_BUILD_BENCH OFF)
  set(TB_BUILD_MODEL OFF)
  set(TB_UNITY_BUILD OFF)
endif()
set(CMAKE_UNITY_BUILD ${TB_UNITY_BUILD})
set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(TbHelpers)

find_package(Eigen3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)
# Asking OpenMesh for a version fails on Debian 12: ask for none.
find_package(OpenMesh REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
find_path(FLITE_INCLUDE_DIR flite/flite.h REQUIRED)
find_library(FLITE_LIB flite REQUIRED)
find_library(FLITE_USENGLISH_LIB flite_usenglish REQUIRED)
find_library(FLITE_CMULEX_LIB flite_cmulex REQUIRED)
find_library(FLITE_SLT_LIB flite_cmu_us_slt REQUIRED)
find_library(FLITE_RMS_LIB flite_cmu_us_rms REQUIRED)
find_library(FLITE_AWB_LIB flite_cmu_us_awb REQUIRED)
# The forced aligner (speech/aligner.cpp): pocketsphinx (its en-us model is data,
# found at run time). Debian's sphinxbase.pc names /usr/include/sphinxbase, which
# does not exist, so the pkg-config target cannot be used.
find_path(POCKETSPHINX_INCLUDE_DIR pocketsphinx.h PATH_SUFFIXES pocketsphinx REQUIRED)
find_path(SPHINXBASE_INCLUDE_DIR sphinxbase/fsg_model.h REQUIRED)
find_library(POCKETSPHINX_LIB pocketsphinx REQUIRED)
find_library(SPHINXBASE_LIB sphinxbase REQUIRED)
add_library(tb_pocketsphinx INTERFACE IMPORTED)
set_target_properties(tb_pocketsphinx PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "${POCKETSPHINX_INCLUDE_DIR};${SPHINXBASE_INCLUDE_DIR}"
  INTERFACE_LINK_LIBRARIES "${POCKETSPHINX_LIB};${SPHINXBASE_LIB}")

# libtorch (CPU), for the model layer only (model/CMakeLists.txt). Found here
# so that its imported targets are visible to the model tests too.
if(TB_BUILD_MODEL)
  find_package(Torch REQUIRED)
endif()

if(TB_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

tb_write_git_hash()

add_subdirectory(core)
add_subdirectory(datasets/formats)
add_subdirectory(datasets)
add_subdirectory(datasets/synth)
add_subdirectory(speech)
add_subdirectory(metrics)
add_subdirectory(baselines)
add_subdirectory(evaluation)
add_subdirectory(reports)
add_subdirectory(reports/render)
add_subdirectory(model)
add_subdirectory(pipelines)
add_subdirectory(runners)
if(TB_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(TB_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(TB_FUZZ)
  add_subdirectory(fuzz)
endif()
