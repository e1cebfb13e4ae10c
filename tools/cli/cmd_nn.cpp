#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "core/error.h"
#include "snn/fixture.h"

namespace casrl::cli {

namespace {

struct CheckFixtureOptions {
  std::vector<std::string> files;
  double tol = -1.0;  // < 0: 1e-9 in double, 1e-5 in float
  bool use_float = false;
  bool quiet = false;
};

void print_report(const snn::CheckReport& r, bool quiet) {
  std::printf("%s (%s, tol %.1e)\n", r.file.c_str(), r.precision.c_str(), r.tol);
  for (const auto& l : r.lines) {
    if (!quiet || !l.pass) {
      std::printf("  %-4s %-52s max_rel_err %.3e  (scale %.3e, %zu values)\n", l.pass ? "ok" : "FAIL", l.name.c_str(),
                  l.error, l.ref_scale, l.count);
    }
  }
  // One summary line per group: outputs, spike counts, intermediates, parameter grads, input grads, PPO.
  struct Group {
    const char* prefix;
    double worst = 0.0;
    std::size_t n = 0;
  };
  Group groups[] = {{"outputs.spike_counts"}, {"outputs."}, {"intermediates."}, {"grads.input."}, {"grads."},
                    {"grad_summaries."},      {"ppo."}};
  for (const auto& l : r.lines) {
    for (auto& g : groups) {
      if (l.name.rfind(g.prefix, 0) == 0) {
        g.worst = std::max(g.worst, l.error);
        ++g.n;
        break;
      }
    }
  }
  for (const auto& g : groups) {
    if (g.n > 0) std::printf("  %-22s %4zu checks, max_rel_err %.3e\n", g.prefix, g.n, g.worst);
  }
  const auto* w = r.worst();
  std::printf("  %s: %zu checks, worst %.3e (%s)\n", r.pass() ? "PASS" : "FAIL", r.lines.size(), w ? w->error : 0.0,
              w ? w->name.c_str() : "-");
}

}  // namespace

void add_nn_command(CLI::App& app) {
  auto* nn = app.add_subcommand("nn", "Spiking actor / critic networks: fixture checks");
  nn->require_subcommand(1);
  auto opt = std::make_shared<CheckFixtureOptions>();
  auto* cf = nn->add_subcommand("check-fixture", "Compare the networks against golden fixture files");
  cf->add_option("files", opt->files, "Fixture JSON files (casrl-fixture-v1)")->required();
  cf->add_option("--tol", opt->tol, "Tolerance on max |ours - ref| / max |ref| (default 1e-9, --float 1e-5)");
  cf->add_flag("--float", opt->use_float, "Run in float32 instead of float64");
  cf->add_flag("-q,--quiet", opt->quiet, "Print only failing tensors and the per-group summary");
  cf->callback([opt] {
    const double tol = opt->tol >= 0.0 ? opt->tol : (opt->use_float ? 1e-5 : 1e-9);
    bool all = true;
    std::string input_errors;
    for (const auto& f : opt->files) {
      try {
        const auto r = opt->use_float ? snn::check_fixture<float>(f, tol) : snn::check_fixture<double>(f, tol);
        print_report(r, opt->quiet);
        all = all && r.pass();
      } catch (const InputError& e) {
        // Keep checking the other files; report the bad one at the end (exit code 3).
        std::printf("%s: ERROR %s\n", f.c_str(), e.what());
        input_errors += (input_errors.empty() ? "" : "; ") + std::string(e.what());
      }
    }
    std::fflush(stdout);
    if (!input_errors.empty()) throw InputError(input_errors);
    if (!all) throw Error("fixture check failed: values above tolerance");  // exit code 1
  });
}

}  // namespace casrl::cli
