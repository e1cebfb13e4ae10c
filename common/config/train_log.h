#pragma once
// The training log (RUN_DIR/train_log.csv, one row per update, written by `casrl train`) and its plot: a grid of
// small SVG line charts like the paper's Fig. 6 training curves (reward and success rate first).
#include <filesystem>
#include <string>
#include <vector>

namespace casrl::config {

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

// Columns the plot knows, in panel order (headline panels first). The x axis is `update` (else the row number).
const std::vector<std::string>& plotted_columns();

// One panel per known column present in the log (except the x column). Throws InputError if there is none.
std::string render_training_curves(const TrainLog& log, const std::string& title);

}  // namespace casrl::config
