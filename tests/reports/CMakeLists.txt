# plot_test.cpp decodes the PNGs it checks with zlib.
find_package(ZLIB REQUIRED)
tb_add_test(reports_tests SRCS tables_test.cpp paper_tables_test.cpp plot_test.cpp mouth_plot_test.cpp DEPS tb_reports ZLIB::ZLIB)
