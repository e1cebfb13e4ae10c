#include "rl/selection.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <regex>
#include <sstream>

#include "config/config.h"
#include "config/train_log.h"
#include "core/error.h"
#include "eval/harness.h"
#include "eval/metrics.h"
#include "rl/snn_policy.h"

namespace casrl::rl {

namespace fs = std::filesystem;

namespace {

void fnv1a(std::uint32_t& h, const std::string& bytes) {
  for (const unsigned char c : bytes) {
    h ^= c;
    h *= 16777619u;
  }
}

// Whether a log holds a row beyond its header (a run stopped before its first score leaves only the header).
bool has_rows(const fs::path& p) {
  if (!fs::exists(p)) return false;
  std::ifstream in(p);
  std::string line;
  int lines = 0;
  while (lines < 2 && std::getline(in, line)) lines += line.empty() ? 0 : 1;
  return lines >= 2;
}

std::string column_for(int n) { return fmt::format("fail_{:02d}", n); }

std::vector<std::string> log_columns(const std::vector<int>& ns) {
  std::vector<std::string> cols = {"update", "samples", "set_id"};
  for (int n : ns) cols.push_back(column_for(n));
  cols.insert(cols.end(), {"sum", "best"});
  return cols;
}

}  // namespace

ValidationSelector::ValidationSelector(const SelectionOptions& opt, const fs::path& run_dir, int threads,
                                       std::optional<std::int64_t> resumed_at)
    : opt_(opt), run_dir_(run_dir), threads_(std::max(1, threads)) {
  if (opt_.every < 1) throw UsageError(fmt::format("--select-every must be at least 1, got {}", opt_.every));
  if (!fs::is_directory(opt_.val_dir)) {
    throw InputError("--select-on: " + opt_.val_dir.string() + " is not a folder (make one with casrl testcases)");
  }
  // The set: every agents_NN.csv of the folder, by N.
  const std::regex name(R"(agents_(\d\d)\.csv)");
  for (const auto& e : fs::directory_iterator(opt_.val_dir)) {
    std::smatch m;
    const std::string file = e.path().filename().string();
    if (e.is_regular_file() && std::regex_match(file, m, name)) ns_.push_back(std::stoi(m[1].str()));
  }
  std::sort(ns_.begin(), ns_.end());
  if (ns_.empty()) {
    throw InputError("--select-on: " + opt_.val_dir.string() + " holds no agents_NN.csv (make one with casrl testcases)");
  }
  std::uint32_t h = 2166136261u;
  for (int n : ns_) {
    const fs::path p = sim::test_case_path(opt_.val_dir, n);
    sets_.push_back(sim::load_test_cases(p));  // InputError naming the file and line
    if (sets_.back().empty() || sets_.back().front().agents.size() != static_cast<std::size_t>(n)) {
      throw InputError(fmt::format("{}: expected cases of {} agents", p.string(), n));
    }
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    fnv1a(h, p.filename().string());
    fnv1a(h, ss.str());
  }
  set_id_ = h;

  const fs::path log_path = run_dir_ / kLogName;
  const fs::path best_path = run_dir_ / kBestName;
  if (resumed_at && has_rows(log_path)) {
    const config::TrainLog prior = config::read_train_log(log_path);
    const int c_update = prior.column("update"), c_set = prior.column("set_id"), c_sum = prior.column("sum");
    if (c_update < 0 || c_set < 0 || c_sum < 0) {
      throw InputError(log_path.string() + ": not a selection log (needs update, set_id and sum columns)");
    }
    for (const auto& row : prior.rows) {
      const auto id = static_cast<std::uint32_t>(row[static_cast<std::size_t>(c_set)]);
      if (id != set_id_) {
        throw InputError(fmt::format("{} was made on another validation set (set_id {}, {} is {}): move {} and {} "
                                     "away or use another --run-dir",
                                     log_path.string(), id, opt_.val_dir.string(), set_id_, kLogName, kBestName));
      }
      const auto u = static_cast<std::int64_t>(row[static_cast<std::size_t>(c_update)]);
      if (u > *resumed_at) continue;  // after the checkpoint: about to be redone (CsvLog sets it aside)
      const double sum = row[static_cast<std::size_t>(c_sum)];
      if (!best_ || sum < best_->sum) {
        ValidationScore s;
        s.update = u;
        s.sum = sum;
        s.best = true;
        for (int n : ns_) {
          const int c = prior.column(column_for(n));
          s.n_agents.push_back(n);
          s.pct_failures.push_back(c >= 0 ? row[static_cast<std::size_t>(c)] : std::numeric_limits<double>::quiet_NaN());
        }
        best_ = s;
      }
    }
  }
  if (!resumed_at && has_rows(log_path)) {
    throw UsageError("run folder " + run_dir_.string() + " already holds " + kLogName +
                     "; use --resume or another --run-dir");
  }
  if (fs::exists(best_path) && !best_) {
    throw InputError(best_path.string() + " exists but " + log_path.string() +
                     " has no evaluation behind it: move it away before selecting in this run folder");
  }
  if (best_) {
    spdlog::info("selection on {} (set_id {}): best so far {:.1f} at update {}", opt_.val_dir.string(), set_id_,
                 best_->sum, best_->update);
  }
  log_ = std::make_unique<config::CsvLog>(log_path, log_columns(ns_), resumed_at.has_value(), resumed_at);
}

ValidationSelector::~ValidationSelector() = default;

ValidationScore ValidationSelector::evaluate(const snn::ActorNet<float>& actor, const config::TrainConfig& cfg,
                                             std::int64_t update, std::int64_t samples) {
  // Each thread acts with its own copy of the actor, exactly as `casrl eval --policy ckpt:` does.
  const eval::PolicyFactory factory = [&] { return make_eval_policy(actor, cfg); };
  ValidationScore s;
  s.update = update;
  s.n_agents = ns_;
  for (std::size_t i = 0; i < ns_.size(); ++i) {
    eval::EvalOptions eo;
    eo.protocol = eval::Protocol::kTable1;
    eo.threads = threads_;
    eo.show_progress = false;
    const eval::Table1Metrics m = eval::compute_table1(eval::run_cases(sets_[i], factory, eo));
    s.pct_failures.push_back(m.pct_failures);
    s.sum += m.pct_failures;
  }
  s.best = !best_ || s.sum < best_->sum;
  config::CsvRow row = log_->new_row();
  row.set("update", fmt::format("{}", update))
      .set("samples", fmt::format("{}", samples))
      .set("set_id", fmt::format("{}", set_id_))
      .set("sum", fmt::format("{:.3f}", s.sum))
      .set("best", s.best ? "1" : "0");
  std::string parts;
  for (std::size_t i = 0; i < ns_.size(); ++i) {
    row.set(column_for(ns_[i]), fmt::format("{:.3f}", s.pct_failures[i]));
    parts += fmt::format("{}N={} {:.1f}%", i == 0 ? "" : ", ", ns_[i], s.pct_failures[i]);
  }
  log_->row(row);
  spdlog::info("validation at update {}: {} (sum {:.1f}; {})", update, parts, s.sum,
               s.best ? "the best so far" : fmt::format("best {:.1f} at update {}", best_->sum, best_->update));
  if (s.best) best_ = s;
  return s;
}

}  // namespace casrl::rl
