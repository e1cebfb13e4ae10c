#pragma once
// Minimal CSV reader for test fixtures: header row, comma-separated cells, no quoting.
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace casrl::testing {

class CsvTable {
 public:
  explicit CsvTable(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error("cannot open " + path);
    std::string line;
    std::getline(in, line);
    header_ = split(line);
    for (std::size_t i = 0; i < header_.size(); ++i) index_[header_[i]] = i;
    while (std::getline(in, line)) {
      if (!line.empty()) rows_.push_back(split(line));
    }
  }
  std::size_t size() const { return rows_.size(); }
  bool has(const std::string& col) const { return index_.count(col) != 0; }
  const std::string& cell(std::size_t row, const std::string& col) const {
    return rows_.at(row).at(index_.at(col));
  }
  double num(std::size_t row, const std::string& col) const { return std::strtod(cell(row, col).c_str(), nullptr); }
  const std::vector<std::string>& header() const { return header_; }

 private:
  static std::vector<std::string> split(const std::string& line) {
    std::vector<std::string> out;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) {
      if (!cell.empty() && cell.back() == '\r') cell.pop_back();
      out.push_back(cell);
    }
    if (!line.empty() && line.back() == ',') out.emplace_back();
    return out;
  }
  std::vector<std::string> header_;
  std::map<std::string, std::size_t> index_;
  std::vector<std::vector<std::string>> rows_;
};

}  // namespace casrl::testing
