tb_add_library(tb_runners
  SRCS
    cli.cpp
    commands.cpp
    inspect.cpp
    render.cpp
    score.cpp                # talkbench score
    demo.cpp demo_run.cpp    # talkbench demo
    synth.cpp                # talkbench synth
    model_loader.cpp
  DEPS tb_datasets tb_evaluation tb_render tb_baselines tb_reports tb_synth ${CMAKE_DL_LIBS})

add_executable(talkbench main.cpp)
target_link_libraries(talkbench PRIVATE tb_runners)
tb_target_flags(talkbench)
if(TB_BUILD_MODEL)
  # Built with talkbench so the plugin is there to open, never linked to it.
  add_dependencies(talkbench tb_model)
endif()
