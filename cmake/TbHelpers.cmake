# Helpers shared by every folder: one library per folder, one test binary per layer.

function(tb_target_flags target)
  target_compile_options(${target} PRIVATE -Wall -Wextra
    "-fmacro-prefix-map=${PROJECT_SOURCE_DIR}/=")
  if(TB_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(TB_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

# tb_add_library(NAME SRCS a.cpp b.cpp DEPS tb_core fmt::fmt [PRIVATE_DEPS ...] [SHARED])
function(tb_add_library name)
  cmake_parse_arguments(ARG "SHARED" "" "SRCS;DEPS;PRIVATE_DEPS" ${ARGN})
  if(ARG_SHARED)
    add_library(${name} SHARED ${ARG_SRCS})
  else()
    add_library(${name} STATIC ${ARG_SRCS})
    set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  endif()
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  tb_target_flags(${name})
endfunction()

# tb_add_test(NAME SRCS a_test.cpp ... DEPS tb_core)
# One GoogleTest binary per layer, registered with gtest_discover_tests so
# `ctest -R <layer>` selects it. Tests that need ../shared/assets find it through
# TB_SHARED_ASSETS (compiled in, overridable by the environment variable).
function(tb_add_test name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SRCS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} tb_test_support GTest::gtest GTest::gtest_main)
  tb_target_flags(${name})
  # A test that calls GTEST_SKIP() (no display, no ../shared assets) is
  # reported by ctest as skipped, not as passed.
  gtest_discover_tests(${name} TEST_PREFIX "${name}." DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "TB_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
               SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endfunction()

# Writes the git hash into a generated header at build time, touching it only
# when the hash changes so that nothing rebuilds needlessly.
function(tb_write_git_hash)
  set(out ${PROJECT_BINARY_DIR}/generated/tb_git_hash.h)
  add_custom_target(tb_git_hash
    COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${out}
            -P ${PROJECT_SOURCE_DIR}/cmake/WriteGitHash.cmake
    BYPRODUCTS ${out}
    COMMENT "" VERBATIM)
endfunction()

# tb_embed_json(OUT_VAR SYMBOL name FILES a.json b.json COMMENT "..."): a
# generated .cpp (its path in OUT_VAR) defining tb::detail::<name>() with the
# files' texts (cmake/EmbedJson.cmake). Add ${OUT_VAR} to a library's SRCS.
function(tb_embed_json out_var)
  cmake_parse_arguments(ARG "" "SYMBOL;COMMENT" "FILES" ${ARGN})
  set(out ${CMAKE_CURRENT_BINARY_DIR}/generated/${ARG_SYMBOL}.cpp)
  string(REPLACE ";" "|" files_arg "${ARG_FILES}")
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} "-DOUT=${out}" "-DFILES=${files_arg}" "-DSYMBOL=${ARG_SYMBOL}"
            -P ${PROJECT_SOURCE_DIR}/cmake/EmbedJson.cmake
    DEPENDS ${ARG_FILES} ${PROJECT_SOURCE_DIR}/cmake/EmbedJson.cmake ${PROJECT_SOURCE_DIR}/cmake/WriteIfChanged.cmake
    COMMENT "${ARG_COMMENT}"
    VERBATIM)
  set(${out_var} ${out} PARENT_SCOPE)
endfunction()
