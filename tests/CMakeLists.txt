tb_add_library(tb_test_support SRCS support/test_support.cpp DEPS tb_core GTest::gtest)
target_compile_definitions(tb_test_support PRIVATE TB_SOURCE_DIR_COMPILED="${PROJECT_SOURCE_DIR}")

add_subdirectory(core)
add_subdirectory(formats)
add_subdirectory(datasets)
add_subdirectory(synth)
add_subdirectory(speech)
add_subdirectory(metrics)
add_subdirectory(baselines)
add_subdirectory(evaluation)
add_subdirectory(reports)
add_subdirectory(render)
add_subdirectory(pipelines)
add_subdirectory(runners)
add_subdirectory(model)

# docs/faults.md: every row names a test, and every test it names exists.
add_test(NAME docs.FaultsCatalogue COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_faults_catalogue.sh)
