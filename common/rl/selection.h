#pragma once
// Checkpoint selection on a validation set of casrl's own (`casrl testcases`), never on the 500-case test sets
// (issue 10, "honest selection"). Every `every` updates the learner's actor runs every case of the set exactly as
// `casrl eval --testcases DIR` does (table1 protocol, greedy); the score is the sum over N of %fail, lower is
// better. RUN/selection.csv logs every evaluation; the caller writes RUN/best.ckpt when a score beats every
// earlier one of the run.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "config/casrl.pb.h"
#include "sim/testcases.h"
#include "snn/net.h"

namespace casrl::config {
class CsvLog;
}

namespace casrl::rl {

struct SelectionOptions {
  std::filesystem::path val_dir;  // empty: no selection
  std::int64_t every = 200;       // updates between evaluations
};

struct ValidationScore {
  std::int64_t update = 0;
  std::vector<int> n_agents;         // the set's agent counts, ascending
  std::vector<double> pct_failures;  // per N
  double sum = 0;                    // the score
  bool best = false;                 // lower than every earlier score of the run
};

class ValidationSelector {
 public:
  static constexpr const char* kLogName = "selection.csv";
  static constexpr const char* kBestName = "best.ckpt";

  // Loads every agents_NN.csv of opt.val_dir (InputError naming the folder or file when there is none or one is
  // malformed). Resuming (`resumed_at` set), reads the best score so far back from RUN/selection.csv; InputError
  // when that log was made on another validation set, or when RUN/best.ckpt exists without a log row behind it.
  ValidationSelector(const SelectionOptions& opt, const std::filesystem::path& run_dir, int threads,
                     std::optional<std::int64_t> resumed_at);
  ~ValidationSelector();
  ValidationSelector(const ValidationSelector&) = delete;
  ValidationSelector& operator=(const ValidationSelector&) = delete;

  bool due(std::int64_t update) const { return opt_.every > 0 && update > 0 && update % opt_.every == 0; }
  // Runs the set with copies of `actor` and logs the row. `samples` goes into the row.
  ValidationScore evaluate(const snn::ActorNet<float>& actor, const config::TrainConfig& cfg, std::int64_t update,
                           std::int64_t samples);
  std::filesystem::path best_path() const { return run_dir_ / kBestName; }
  const std::optional<ValidationScore>& best() const { return best_; }
  // FNV-1a (32 bit, so that it is exact in the CSV's doubles) of the set's file names and bytes.
  std::uint32_t set_id() const { return set_id_; }

 private:
  SelectionOptions opt_;
  std::filesystem::path run_dir_;
  int threads_;
  std::vector<int> ns_;
  std::vector<std::vector<sim::TestCase>> sets_;
  std::uint32_t set_id_ = 0;
  std::optional<ValidationScore> best_;
  std::unique_ptr<config::CsvLog> log_;
};

}  // namespace casrl::rl
