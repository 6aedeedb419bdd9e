# Test support for the render tests, render_check and render_bench: a synthetic
# run folder and checks on pictures (PNG through VTK's reader and writer). Not
# part of talkbench or of its render plugin.
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOImage IOXML IOPLY)
tb_add_library(tb_render_test_support
  SRCS image_check.cpp synthetic_run.cpp
  DEPS tb_render tb_reports
  PRIVATE_DEPS ${VTK_LIBRARIES})

# Pure parts (no display): colour maps, weighting masks, the gallery, image checks.
tb_add_test(render_pure_tests
  SRCS colormap_test.cpp gallery_test.cpp
  DEPS tb_render tb_render_test_support)

# Renders need an X display: ctest runs this binary under `xvfb-run -a` as one
# entry (gtest discovery would start one X server per test). Without xvfb-run
# it runs bare and the display tests GTEST_SKIP. It calls the renders both
# directly (tb_render) and through the plugin as talkbench does (tb_runners).
add_executable(render_tests render_test.cpp)
target_link_libraries(render_tests PRIVATE tb_render tb_render_test_support tb_runners tb_test_support
  ${VTK_LIBRARIES} GTest::gtest GTest::gtest_main)
tb_target_flags(render_tests)
target_compile_definitions(render_tests PRIVATE TB_TALKBENCH_PATH="$<TARGET_FILE:talkbench>"
  TB_RENDER_PLUGIN_PATH="$<TARGET_FILE:tb_render_plugin>")
add_dependencies(render_tests talkbench tb_render_plugin)
vtk_module_autoinit(TARGETS render_tests MODULES ${VTK_LIBRARIES})
find_program(TB_XVFB_RUN xvfb-run)
if(TB_XVFB_RUN)
  # A server number of its own (-a searches upwards from it) and a 24-bit
  # screen. -noreset: Xvfb resets when its last client disconnects, and a test
  # that opens its window during the reset gets "bad X server connection" or
  # a garbled frame; each test closes its windows, so without it the renders
  # fail at random.
  add_test(NAME render_tests COMMAND ${TB_XVFB_RUN} -a -n 173 -s "-screen 0 1280x1024x24 -noreset"
    $<TARGET_FILE:render_tests>)
else()
  add_test(NAME render_tests COMMAND render_tests)
endif()
# One entry for all its tests: when any of them skips (no display: run bare),
# ctest says so instead of "passed".
set_tests_properties(render_tests PROPERTIES ENVIRONMENT "TB_SOURCE_DIR=${PROJECT_SOURCE_DIR}" TIMEOUT 120
  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")

# The CI render check's tool (scripts/ci_render_check.sh): synthetic runs,
# picture checks, the golden comparison.
add_executable(render_check render_check.cpp)
target_link_libraries(render_check PRIVATE tb_render tb_render_test_support)
tb_target_flags(render_check)
