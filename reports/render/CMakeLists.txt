# tb_render_client: libtb_render.so (below) opened with dlopen, its C ABI as
# C++; no VTK. The pipelines and render commands call it.
tb_add_library(tb_render_client
  SRCS render_loader.cpp
  DEPS tb_core tb_reports)

# The only production code that links VTK (9.1, Debian). It renders through X
# (GLX): headless machines run it under `xvfb-run -a`; require_display() checks
# first.
find_package(VTK REQUIRED COMPONENTS
  CommonCore CommonDataModel CommonColor RenderingCore RenderingOpenGL2 RenderingAnnotation
  RenderingFreeType RenderingContext2D RenderingContextOpenGL2 ChartsCore ViewsContext2D
  InteractionStyle IOImage IOXML IOPLY FiltersCore)
find_package(X11 REQUIRED)

# The renders as a C++ library (render.h, colormap.h). The plugin below wraps
# it; the render tests, render_check and render_bench call it directly.
# talkbench never links it.
tb_add_library(tb_render
  SRCS
    colormap.cpp
    render.cpp
  DEPS tb_reports tb_formats
  PRIVATE_DEPS ${VTK_LIBRARIES} X11::X11)
# Without the module auto-initialisation no real render window is created.
vtk_module_autoinit(TARGETS tb_render MODULES ${VTK_LIBRARIES})

# libtb_render.so: the plugin (plugin.h, a C ABI) that talkbench opens with
# dlopen for render, score --render and demo --render (reports/render/render_loader.h).
# Only tb_render_plugin() is exported: the static libraries inside are hidden.
tb_add_library(tb_render_plugin SHARED
  SRCS plugin.cpp
  PRIVATE_DEPS tb_render VTK::CommonCore)  # CommonCore: vtkVersion.h
set_target_properties(tb_render_plugin PROPERTIES OUTPUT_NAME tb_render
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_link_options(tb_render_plugin PRIVATE -Wl,--exclude-libs,ALL)
if(NOT TB_SANITIZE AND NOT TB_FUZZ)
  # Every symbol resolved at link time, not at dlopen (the sanitizer runtimes
  # are resolved at load time, hence not with them).
  target_link_options(tb_render_plugin PRIVATE -Wl,--no-undefined)
endif()
