tb_add_library(tb_runners
  SRCS
    cli.cpp
    commands.cpp
    inspect.cpp
    render.cpp
    score.cpp                # talkbench score
    demo.cpp demo_run.cpp    # talkbench demo
    synth.cpp                # talkbench synth
    mel.cpp                  # talkbench mel
    g2p.cpp                  # talkbench g2p
    align.cpp                # talkbench align
    model_commands.cpp       # talkbench checkpoint, infer, edit, w2v2
    model_run.cpp            # the model plugin's C ABI as C++; one item's inputs
    model_predictions.cpp    # score --pred model:CKPT / torchscript:FILE
    training_data.cpp        # a dataset's items for Stage I / Stage II training
    training_run.cpp         # one training run: the plugin, progress, train.json, the loss curve
    train.cpp                # talkbench train
    ablation.cpp             # the ablation pipeline: corpora, Stage I, variants x seeds, scoring, claims
    ablation_analysis.cpp    # its numbers' analysis: the learning check, directions, verdicts, curves, Laplacian energy
    ablation_report.cpp      # its tables.md, tables.tex, report.html
    ablate.cpp               # talkbench ablate
    styles.cpp               # talkbench styles
    slurm.cpp                # sbatch scripts of score --emit-slurm and ablate --emit-slurm
    plugin_loader.cpp        # dlopen of the plugins below
    model_loader.cpp         # libtb_model.so (libtorch)
    render_loader.cpp        # libtb_render.so (VTK)
  DEPS tb_datasets tb_speech tb_model_core tb_evaluation tb_baselines tb_reports tb_synth ${CMAKE_DL_LIBS})
# Test binaries elsewhere in the build tree find the plugins here.
set_source_files_properties(plugin_loader.cpp PROPERTIES
  COMPILE_DEFINITIONS "TB_BUILD_DIR_COMPILED=\"${PROJECT_BINARY_DIR}\"")

add_executable(talkbench main.cpp)
target_link_libraries(talkbench PRIVATE tb_runners)
tb_target_flags(talkbench)
# Built with talkbench so the plugins are there to open, never linked to it.
add_dependencies(talkbench tb_render_plugin)
if(TB_BUILD_MODEL)
  add_dependencies(talkbench tb_model)
endif()
