# DDS transport: entity ownership (dds), wire <-> library conversions with receive-side validation (codec), and
# the rl role interfaces over DDS (channels). Fast DDS headers stay in the .cpp files.
casrl_library(transport
  SOURCES dds.cpp handshake_tracker.cpp codec.cpp channels.cpp monitor.cpp fleet_metrics.cpp rpc.cpp checkpoint_service.cpp
  DEPS casrl::rl casrl::core casrl::idl casrl::security casrl::metrics
  PRIVATE_DEPS spdlog::spdlog fmt::fmt)
