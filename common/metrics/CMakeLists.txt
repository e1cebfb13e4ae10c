# metrics: Prometheus for every process (`--metrics [ADDR:]PORT` of learner, worker, policy server and
# `casrl monitor --prometheus`): the histogram definitions, an exposition built with prometheus-cpp's registry and
# text serializer, and the endpoint served by its pull Exposer (docs/dependencies.md).
casrl_library(metrics
  SOURCES histograms.cpp exposition.cpp metrics_server.cpp
  DEPS casrl::idl casrl::core
  PRIVATE_DEPS prometheus-cpp::pull prometheus-cpp::core spdlog::spdlog fmt::fmt)
