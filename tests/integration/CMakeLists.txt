# Tests that run whole commands or many episodes; selected with `ctest -L integration`.
casrl_add_test(cli_eval_test SOURCES cli_eval_test.cpp LABELS integration)
add_dependencies(cli_eval_test casrl_cli)
casrl_add_test(eval_table1_test SOURCES eval_table1_test.cpp LIBS casrl::eval LABELS integration)
casrl_add_test(train_test SOURCES train_test.cpp LIBS casrl::rl LABELS integration)
casrl_add_test(cli_train_test SOURCES cli_train_test.cpp LABELS integration)
add_dependencies(cli_train_test casrl_cli)
casrl_add_test(model_regression_test SOURCES model_regression_test.cpp LIBS casrl::rl casrl::eval LABELS integration)
# Learner + worker processes over DDS on this machine (fault injection, restarts, scenario commands).
casrl_add_test(fleet_test SOURCES fleet_test.cpp LIBS casrl::transport casrl::config casrl::core LABELS integration
  LOCK casrl_fleet)
add_dependencies(fleet_test casrl_cli casrl_learner casrl_worker)
