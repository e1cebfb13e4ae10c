# Tests that run whole commands or many episodes; selected with `ctest -L integration`.
casrl_add_test(cli_eval_test SOURCES cli_eval_test.cpp LABELS integration)
add_dependencies(cli_eval_test casrl_cli)
