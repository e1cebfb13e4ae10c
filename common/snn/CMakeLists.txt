# snn: the CASRL spiking actor, the GTrMean critic, PPO pieces, parameter files and the fixture checker.
casrl_library(snn
  SOURCES config.cpp params.cpp batch.cpp actor.cpp critic.cpp ppo.cpp fixture.cpp fast_actor.cpp spike_product.cpp net.cpp ablation_actors.cpp lstm_critic.cpp
  DEPS casrl::core Eigen3::Eigen
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
# The networks' elementwise loops (neuron steps, surrogates, gates, running sums) vectorise only at -O3 with g++ 12
# (-O2 allows only the "very cheap" vectoriser); no reassociation is enabled, so results are the same bits.
casrl_hot_path(casrl_snn)
