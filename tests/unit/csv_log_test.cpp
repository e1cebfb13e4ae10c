// config::CsvLog: the header once (also on append), rows checked against the one column list, write failures as
// OutputErrors naming the file.
#include <catch2/catch.hpp>

#include <cmath>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "config/train_log.h"
#include "core/error.h"

namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
  std::stringstream ss;
  ss << std::ifstream(p).rdbuf();
  return ss.str();
}

fs::path tmp(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("casrl-csvlog-" + std::to_string(::getpid()) + "-" + name);
  fs::remove(p);
  return p;
}

}  // namespace

TEST_CASE("a CSV log writes its header once and appends rows after a resume", "[csv]") {
  const fs::path p = tmp("append.csv");
  {
    casrl::config::CsvLog log(p, {"update", "value_loss"}, true);
    log.row({"1", "0.5"});
  }
  {
    casrl::config::CsvLog log(p, {"update", "value_loss"}, true);
    log.row({"2", "0.25"});
  }
  REQUIRE(slurp(p) == "update,value_loss\n1,0.5\n2,0.25\n");
  {
    casrl::config::CsvLog log(p, {"update", "value_loss"}, false);  // a new run starts the file again
    log.row({"1", "0.4"});
  }
  REQUIRE(slurp(p) == "update,value_loss\n1,0.4\n");
  // The reader finds the writer's columns by their names.
  const auto table = casrl::config::parse_train_log(slurp(p), p.string());
  REQUIRE(table.column("value_loss") == 1);
  REQUIRE(table.rows.size() == 1);
  fs::remove(p);
}

TEST_CASE("a CSV log refuses a row that does not match its columns", "[csv]") {
  const fs::path p = tmp("mismatch.csv");
  casrl::config::CsvLog log(p, casrl::config::learner_log_columns(), false);
  REQUIRE_THROWS_AS(log.row({"1", "2"}), casrl::OutputError);
  REQUIRE_THROWS_WITH(log.row({"1"}), Catch::Contains("a row of 1 cells for " +
                                                     std::to_string(casrl::config::learner_log_columns().size()) +
                                                     " columns"));
  fs::remove(p);
}

TEST_CASE("a CSV row is filled by column name and refuses unknown or missing columns", "[csv]") {
  const fs::path p = tmp("named.csv");
  {
    casrl::config::CsvLog log(p, {"update", "goal_rate", "eval_goal_rate"}, false);
    casrl::config::CsvRow row = log.new_row();
    row.set("eval_goal_rate", "").set("update", "3").set("goal_rate", "0.5");  // any order
    log.row(row);
    casrl::config::CsvRow bad = log.new_row();
    REQUIRE_THROWS_WITH(bad.set("no_such_column", "1"), Catch::Contains("no column 'no_such_column'"));
    bad.set("update", "4");
    REQUIRE_THROWS_WITH(log.row(bad), Catch::Contains("column 'goal_rate' left unset"));
  }
  REQUIRE(slurp(p) == "update,goal_rate,eval_goal_rate\n3,0.5,\n");
  const auto table = casrl::config::parse_train_log(slurp(p), p.string());
  REQUIRE(std::isnan(table.rows[0][2]));  // an empty cell reads as missing
  fs::remove(p);
}

TEST_CASE("appending to a log with other columns keeps the old file and starts a new one", "[csv]") {
  const fs::path p = tmp("older.csv");
  const fs::path aside = tmp("older.1.csv");
  fs::remove(aside);
  {
    casrl::config::CsvLog log(p, {"update", "value_loss"}, false);
    log.row({"1", "0.5"});
  }
  {
    casrl::config::CsvLog log(p, {"update", "value_loss", "goal_rate"}, true);  // a newer build's columns
    log.row({"2", "0.25", "0.1"});
  }
  REQUIRE(slurp(aside) == "update,value_loss\n1,0.5\n");  // nothing stored is lost
  REQUIRE(slurp(p) == "update,value_loss,goal_rate\n2,0.25,0.1\n");
  fs::remove(p);
  fs::remove(aside);
}

TEST_CASE("a CSV log on a full disk reports an OutputError naming the file", "[csv]") {
  const fs::path link = tmp("full.csv");
  fs::create_symlink("/dev/full", link);
  REQUIRE_THROWS_WITH(casrl::config::CsvLog(link, {"update"}, false),
                      Catch::Contains("cannot write " + link.string()) && Catch::Contains("No space left"));
  fs::remove(link);
}

TEST_CASE("a resumed log moves the rows after its checkpoint's update aside instead of repeating them", "[csv]") {
  // A run logged updates 1-5, checkpointed at 3 and died: the resumed run redoes 4 and 5.
  const fs::path p = tmp("resumed.csv");
  const fs::path aside = fs::path(p).replace_extension(".superseded.csv");
  fs::remove(aside);
  {
    casrl::config::CsvLog log(p, {"update", "loss"}, false);
    for (int u = 1; u <= 5; ++u) log.row({std::to_string(u), "0." + std::to_string(u)});
  }
  {
    casrl::config::CsvLog log(p, {"update", "loss"}, true, 3);
    log.row({"4", "0.44"});
  }
  CHECK(slurp(p) == "update,loss\n1,0.1\n2,0.2\n3,0.3\n4,0.44\n");
  CHECK(slurp(aside) == "update,loss\n4,0.4\n5,0.5\n");
  {
    // A second resume from the same checkpoint adds to the same side file under one header; nothing is lost.
    casrl::config::CsvLog log(p, {"update", "loss"}, true, 3);
  }
  CHECK(slurp(p) == "update,loss\n1,0.1\n2,0.2\n3,0.3\n");
  CHECK(slurp(aside) == "update,loss\n4,0.4\n5,0.5\n4,0.44\n");
  {
    // Without a checkpoint update (or with every row at or before it) the log is left as it is.
    casrl::config::CsvLog log(p, {"update", "loss"}, true, 3);
    casrl::config::CsvLog log2(p, {"update", "loss"}, true);
  }
  CHECK(slurp(p) == "update,loss\n1,0.1\n2,0.2\n3,0.3\n");
  fs::remove(p);
  fs::remove(aside);
}
