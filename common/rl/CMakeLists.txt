casrl_library(rl
  SOURCES experience.cpp behaviour_cloning.cpp rollout.cpp learner.cpp learner_core.cpp session.cpp snn_policy.cpp trainer.cpp energy.cpp checkpoint_catalogue.cpp log_columns.cpp selection.cpp
  DEPS casrl::sim casrl::eval casrl::snn casrl::config casrl::core Threads::Threads)
casrl_hot_path(casrl_rl)  # the learner's update loops, as in snn/
