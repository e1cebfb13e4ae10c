#pragma once
// Golden-fixture checker (shared/fixtures/README.md, format "casrl-fixture-v1"): loads any fixture generically,
// builds the actor and critic from its config, runs forward and backward and compares every stored tensor.
#include <filesystem>
#include <string>
#include <vector>

#include "snn/batch.h"
#include "snn/config.h"

namespace casrl::snn {

struct CheckLine {
  std::string name;        // e.g. "outputs.logits", "grads.actor.enc.kv.weight", "intermediates.t1.att"
  double error = 0.0;      // max |ours - ref| / max |ref| (absolute when the reference is all zero)
  double ref_scale = 0.0;  // max |ref|
  std::size_t count = 0;   // values compared
  bool pass = true;
};

struct CheckReport {
  std::string file;
  std::string precision;  // "double" or "float"
  double tol = 0.0;
  std::vector<CheckLine> lines;
  bool pass() const;
  const CheckLine* worst() const;
};

// Runs the whole check in precision S (double or float); lines above `tol` fail.
// Throws InputError naming the file and key for a missing file, bad JSON, missing keys or wrong shapes.
template <class S>
CheckReport check_fixture(const std::filesystem::path& file, double tol);

// Pieces of a fixture for tests and tools.
struct FixtureConfig {
  ActorConfig actor;
  CriticConfig critic;
};
FixtureConfig fixture_config(const std::filesystem::path& file);

}  // namespace casrl::snn
