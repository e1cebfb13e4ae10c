# config: the TrainConfig schema (protobuf text format), presets, overrides, validation, checkpoints and the
# training-log reader / plotter.
# GLOBAL: tools/ and tests/ link casrl::config, whose interface names protobuf::libprotobuf.
find_package(Protobuf REQUIRED GLOBAL)
protobuf_generate_cpp(CASRL_PROTO_SRCS CASRL_PROTO_HDRS casrl.proto)
# Generated code is not ours: no casrl warnings on it.
set_source_files_properties(${CASRL_PROTO_SRCS} PROPERTIES COMPILE_OPTIONS -w)

casrl_library(config
  SOURCES config.cpp checkpoint.cpp train_log.cpp ${CASRL_PROTO_SRCS}
  DEPS casrl::core casrl::sim casrl::snn protobuf::libprotobuf)
# "config/casrl.pb.h" lives in the build tree; SYSTEM so the generated header never trips our warnings.
target_include_directories(casrl_config SYSTEM PUBLIC ${PROJECT_BINARY_DIR}/common)
