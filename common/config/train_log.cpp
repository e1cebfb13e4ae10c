#include "config/train_log.h"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "core/error.h"
#include "core/fs.h"

namespace casrl::config {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string_view::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return std::string(s.substr(b, e - b + 1));
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const auto pos = line.find(',', start);
    out.push_back(trim(std::string_view(line).substr(start, pos == std::string::npos ? std::string::npos : pos - start)));
    if (pos == std::string::npos) break;
    start = pos + 1;
  }
  return out;
}

bool parse_cell(const std::string& cell, double& v) {
  if (cell.empty() || cell == "nan" || cell == "NaN" || cell == "-") {
    v = kNaN;
    return true;
  }
  const char* b = cell.data();
  const char* e = b + cell.size();
  if (*b == '+') ++b;
  const auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

}  // namespace

const std::vector<std::string>& learner_log_columns() {
  static const std::vector<std::string> cols = {
      "update",          "wall_s",          "samples",           "samples_per_s",           "update_s",
      "wait_s",          "publish_s",       "lag_mean",          "lag_max",                 "queue_depth",
      "dropped_malformed", "dropped_nonfinite", "dropped_wrong_net", "dropped_unknown_version", "dropped_stale",
      "dropped_overflow", "live_workers",   "policy_loss",       "value_loss",              "entropy",
      "approx_kl",
      // Learning progress, as in train_log.csv: the workers' episodes that ended during this update's collection,
      // then the fixed evaluation every eval_every updates (empty otherwise).
      "episodes",        "goal_rate",       "collision_rate",    "timeout_rate",            "mean_reward",
      "eval_goal_rate",  "eval_reward"};
  return cols;
}

const std::vector<std::string>& train_log_columns() {
  static const std::vector<std::string> cols = {
      "update",     "samples",   "samples_per_s", "episodes",   "goal_rate",  "collision_rate", "timeout_rate",
      "mean_reward", "policy_loss", "value_loss", "entropy",    "approx_kl",  "clip_frac",      "grad_norm",
      "lr",         "omega_g",   "max_agents",    "collect_s",  "update_s",   "eval_goal_rate", "eval_reward"};
  return cols;
}

CsvRow& CsvRow::set(std::string_view column, std::string value) {
  const auto it = std::find(columns_->begin(), columns_->end(), column);
  if (it == columns_->end()) throw std::logic_error(fmt::format("training log: no column '{}'", column));
  const auto i = static_cast<std::size_t>(it - columns_->begin());
  cells_[i] = std::move(value);
  set_[i] = true;
  return *this;
}

const std::vector<std::string>& CsvRow::cells() const {
  for (std::size_t i = 0; i < set_.size(); ++i) {
    if (!set_[i]) throw std::logic_error(fmt::format("training log: column '{}' left unset", (*columns_)[i]));
  }
  return cells_;
}

namespace {

std::string joined(const std::vector<std::string>& cells) {
  std::string line;
  for (const auto& c : cells) {
    if (!line.empty()) line += ',';
    line += c;
  }
  return line;
}

// An existing log with another header (an older build's columns) is kept under NAME.N.csv: appending rows of
// other columns would make it unreadable.
void set_aside_if_other_header(const std::filesystem::path& path, const std::vector<std::string>& columns) {
  std::ifstream in(path);
  std::string header;
  if (!std::getline(in, header)) return;
  if (!header.empty() && header.back() == '\r') header.pop_back();
  if (header == joined(columns)) return;
  in.close();
  for (int n = 1;; ++n) {
    std::filesystem::path aside = path;
    aside.replace_extension(fmt::format(".{}{}", n, path.extension().string()));
    std::error_code ec;
    if (std::filesystem::exists(aside, ec)) continue;
    std::filesystem::rename(path, aside, ec);
    if (ec) throw OutputError("cannot move " + path.string() + " aside (its columns differ): " + ec.message());
    spdlog::warn("{} has other columns (an older build's); kept as {}, starting a new log", path.string(),
                 aside.string());
    return;
  }
}

// Moves the rows whose "update" cell is after `keep_through` to NAME.superseded.csv (appended, with the header)
// and rewrites the log atomically without them. The log's header is `columns` (set_aside_if_other_header ran).
void set_aside_rows_after(const std::filesystem::path& path, const std::vector<std::string>& columns,
                          std::int64_t keep_through) {
  const auto col = std::find(columns.begin(), columns.end(), "update");
  if (col == columns.end()) return;
  const auto idx = static_cast<std::size_t>(col - columns.begin());
  std::ifstream in(path);
  std::string line, kept, later;
  std::size_t n_later = 0;
  bool header = true;
  while (std::getline(in, line)) {
    if (header) {
      kept += line + '\n';
      header = false;
      continue;
    }
    std::size_t begin = 0;
    for (std::size_t k = 0; k < idx && begin != std::string::npos; ++k) {
      begin = line.find(',', begin);
      if (begin != std::string::npos) ++begin;
    }
    std::int64_t u = 0;
    bool after = false;
    if (begin != std::string::npos) {
      const char* first = line.data() + begin;
      const char* last = line.data() + line.size();
      const auto [ptr, err] = std::from_chars(first, last, u);
      after = err == std::errc() && (ptr == last || *ptr == ',' || *ptr == '\r') && u > keep_through;
    }
    (after ? later : kept) += line + '\n';
    n_later += after ? 1 : 0;
  }
  in.close();
  if (n_later == 0) return;
  std::filesystem::path aside = path;
  aside.replace_extension(".superseded" + path.extension().string());
  std::error_code ec;
  const bool aside_new = !std::filesystem::exists(aside, ec) || std::filesystem::file_size(aside, ec) == 0;
  std::FILE* f = std::fopen(aside.c_str(), "a");
  if (f == nullptr) throw OutputError("cannot write " + aside.string() + ": " + std::strerror(errno));
  const std::string out = (aside_new ? joined(columns) + '\n' : std::string()) + later;
  const bool ok = std::fwrite(out.data(), 1, out.size(), f) == out.size();
  if (std::fclose(f) != 0 || !ok) throw OutputError("cannot write " + aside.string());
  write_file_atomic(path, kept);  // the rows are safe in `aside` before they leave the log
  spdlog::warn("{}: {} rows after update {} (redone by this resumed run) moved to {}", path.string(), n_later,
               keep_through, aside.string());
}

}  // namespace

CsvLog::CsvLog(std::filesystem::path path, std::vector<std::string> columns, bool append,
               std::optional<std::int64_t> resumed_at)
    : path_(std::move(path)), columns_(std::move(columns)) {
  std::error_code ec;
  if (append && std::filesystem::is_regular_file(path_, ec) && std::filesystem::file_size(path_, ec) > 0) {
    set_aside_if_other_header(path_, columns_);
    if (resumed_at && std::filesystem::exists(path_, ec)) set_aside_rows_after(path_, columns_, *resumed_at);
  }
  const bool fresh = !append || !std::filesystem::exists(path_, ec) || std::filesystem::file_size(path_, ec) == 0;
  file_ = std::fopen(path_.c_str(), fresh ? "w" : "a");
  if (file_ == nullptr) throw OutputError("cannot write " + path_.string() + ": " + std::strerror(errno));
  if (fresh) row(columns_);  // the header, checked like every row
}

CsvLog::~CsvLog() {
  if (file_ != nullptr) std::fclose(file_);
}

void CsvLog::row(const std::vector<std::string>& cells) {
  if (cells.size() != columns_.size()) {
    throw OutputError(fmt::format("{}: a row of {} cells for {} columns", path_.string(), cells.size(),
                                  columns_.size()));
  }
  std::string line;
  for (const auto& c : cells) {
    if (!line.empty()) line += ',';
    line += c;
  }
  line += '\n';
  errno = 0;
  if (&cells != &columns_ && injected_write_failure(path_)) {  // test hook: data rows fail, the header is written
    throw OutputError("cannot write " + path_.string() + ": " + std::strerror(ENOSPC));
  }
  const bool ok = std::fwrite(line.data(), 1, line.size(), file_) == line.size() && std::fflush(file_) == 0;
  if (!ok) {
    const int err = errno;
    std::clearerr(file_);
    throw OutputError("cannot write " + path_.string() + ": " + (err != 0 ? std::strerror(err) : "write failed"));
  }
}

int TrainLog::column(const std::string& name) const {
  const auto it = std::find(columns.begin(), columns.end(), name);
  return it == columns.end() ? -1 : static_cast<int>(it - columns.begin());
}

const std::vector<LogPanel>& log_panels() {
  static const std::vector<LogPanel> panels = {
      {"mean_reward", "mean episode reward"}, {"goal_rate", "success rate (goal)"},
      {"collision_rate", "collision rate"},   {"timeout_rate", "timeout rate"},
      {"eval_goal_rate", "fixed evaluation: success rate"}, {"eval_reward", "fixed evaluation: mean reward"},
      {"policy_loss", "policy loss"},         {"value_loss", "value loss"},
      {"entropy", "policy entropy"},          {"approx_kl", "approx. KL"},
      {"clip_frac", "clip fraction"},         {"grad_norm", "gradient norm (before clip)"},
      {"lr", "learning rate"},                {"samples", "samples (cumulative)"},
      {"samples_per_s", "samples / s"},
  };
  return panels;
}

const std::vector<std::string>& plotted_columns() {
  static const std::vector<std::string> cols = [] {
    std::vector<std::string> c;
    for (const auto& p : log_panels()) c.push_back(p.column);
    return c;
  }();
  return cols;
}

TrainLog parse_train_log(const std::string& text, const std::string& source) {
  TrainLog log;
  log.source = source;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty() || trim(line)[0] == '#') continue;
    auto cells = split_csv(line);
    if (!have_header) {
      log.columns = std::move(cells);
      have_header = true;
      for (std::size_t i = 0; i < log.columns.size(); ++i) {
        if (log.columns[i].empty()) {
          throw InputError(fmt::format("{}:{}: header column {} has no name", source, line_no, i + 1));
        }
      }
      continue;
    }
    if (cells.size() != log.columns.size()) {
      throw InputError(fmt::format("{}:{}: expected {} fields (as in the header), found {}", source, line_no,
                                   log.columns.size(), cells.size()));
    }
    std::vector<double> row(cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i) {
      if (!parse_cell(cells[i], row[i])) {
        throw InputError(fmt::format("{}:{}: column '{}': '{}' is not a number", source, line_no, log.columns[i],
                                     cells[i]));
      }
    }
    log.rows.push_back(std::move(row));
  }
  if (!have_header) throw InputError(source + ": empty training log (no header line)");
  if (log.rows.empty()) throw InputError(source + ": training log has a header but no data rows");
  bool any = false;
  for (const auto& c : plotted_columns()) any = any || log.column(c) >= 0;
  if (!any) {
    std::string known;
    for (const auto& c : plotted_columns()) known += (known.empty() ? "" : ", ") + c;
    throw InputError(source + ": none of the known columns is present (expected some of: " + known + ")");
  }
  return log;
}

TrainLog read_train_log(const std::filesystem::path& csv) {
  std::error_code ec;
  if (!std::filesystem::exists(csv, ec)) throw InputError(csv.string() + ": no such file (no training log)");
  return parse_train_log(read_file(csv), csv.string());
}

}  // namespace casrl::config
