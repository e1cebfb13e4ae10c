#pragma once
// The per-update training logs: RUN_DIR/train_log.csv (`casrl train`) and RUN_DIR/learner_log.csv (casrl-learner,
// a fleet run): their one column list each, the writer (CsvLog, rows filled by column name) and the reader. The
// plot of these logs lives with the other drawing code (eval/training_curves.h).
#include <cstdio>
#include <filesystem>
#include <string>
#include <string_view>
#include <cstdint>
#include <optional>
#include <vector>

namespace casrl::config {

// The columns of the per-update logs, in file order. Writers check every row against them; readers look their
// values up by these names (one list, so the two cannot drift apart).
const std::vector<std::string>& learner_log_columns();  // RUN_DIR/learner_log.csv (casrl-learner)
const std::vector<std::string>& train_log_columns();    // RUN_DIR/train_log.csv (casrl train; spike_<layer> follow)

// One row of a log, filled by column name, so a writer cannot put a value under the wrong header.
class CsvRow {
 public:
  explicit CsvRow(const std::vector<std::string>& columns) : columns_(&columns), cells_(columns.size()), set_(columns.size()) {}
  // std::logic_error for a name that is not a column (a programming error).
  CsvRow& set(std::string_view column, std::string value);
  // The cells in column order; std::logic_error naming the first column left unset.
  const std::vector<std::string>& cells() const;

 private:
  const std::vector<std::string>* columns_;
  std::vector<std::string> cells_;
  std::vector<bool> set_;
};

// A per-update CSV log: with `append`, adds to an existing non-empty file (a resumed run); else (or when there is
// none) starts the file with the header. An existing file whose header is not this column list (a log of an older
// build) is kept, renamed to NAME.N.csv, and a new file started. Every row is
// flushed. OutputError naming the file when it cannot be opened, a write fails (full disk, /dev/full) or a row
// does not have one cell per column.
// `resumed_at`: the update of the checkpoint a resumed run starts from. Rows of later updates (logged after that
// checkpoint, then lost with the process, and about to be redone) are moved to NAME.superseded.csv, so that the
// log holds each update once and nothing that was written is thrown away.
class CsvLog {
 public:
  CsvLog(std::filesystem::path path, std::vector<std::string> columns, bool append,
         std::optional<std::int64_t> resumed_at = std::nullopt);
  ~CsvLog();
  CsvLog(const CsvLog&) = delete;
  CsvLog& operator=(const CsvLog&) = delete;
  void row(const std::vector<std::string>& cells);
  void row(const CsvRow& r) { row(r.cells()); }
  CsvRow new_row() const { return CsvRow(columns_); }
  const std::vector<std::string>& columns() const { return columns_; }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  std::vector<std::string> columns_;
  std::FILE* file_ = nullptr;
};

struct TrainLog {
  std::string source;                    // file name for messages
  std::vector<std::string> columns;      // header names
  std::vector<std::vector<double>> rows;  // one value per column; NaN for an empty cell or "nan"

  int column(const std::string& name) const;  // index or -1
};

// InputError naming the file (and line) for a missing or empty file, a row with the wrong number of fields,
// a cell that is not a number, or a header without any plottable column.
TrainLog parse_train_log(const std::string& text, const std::string& source);
TrainLog read_train_log(const std::filesystem::path& csv);

// The curves a training log is drawn as: one panel per column, headline panels first (paper Fig. 6: reward and
// success rate vs update). The x axis is `update` (else the row number).
struct LogPanel {
  const char* column;
  const char* title;
};
const std::vector<LogPanel>& log_panels();
const std::vector<std::string>& plotted_columns();  // the columns of log_panels(), in order

}  // namespace casrl::config
