tb_add_test(reports_tests SRCS tables_test.cpp paper_tables_test.cpp DEPS tb_reports)
