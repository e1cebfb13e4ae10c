#pragma once
// Energy estimate of the CASRL spiking actor (spec §8, decision D11): per-layer firing rates, AC/MAC counts of
// the SNN and of the GTr DNN of the same widths (spec 6.8 item 11), pJ per decision at 0.9 pJ / AC, 4.6 pJ / MAC.
//
// Two parts:
//   * collection: SpikeCountingActor wraps an actor so that every act_logits() call (every SnnPolicy::decide)
//     runs the counting forward and adds its spike totals, decisions, valid positions and attention pairs to a
//     SpikeTotals; collect_spikes() runs episodes of test cases through it;
//   * accounting: energy_report() is a pure function of (ActorConfig, SpikeTotals, costs). Every convention it
//     uses is listed by energy_conventions() and printed with the report (docs/energy.md "Energy report").
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sim/policy.h"
#include "sim/testcases.h"
#include "snn/batch.h"
#include "snn/config.h"
#include "snn/net.h"

namespace casrl::rl {

// Layers of the spikegtr_atf actor's spike_counts(), in its order.
const std::vector<std::string>& energy_layers();

// Spike totals over many decisions (a decision = one agent at one environment step = one batch row).
struct SpikeTotals {
  std::vector<snn::LayerSpikes> layers;  // energy_layers() order; count and slots summed
  std::int64_t decisions = 0;            // sum of B
  std::int64_t positions = 0;            // sum of n (valid other-agent positions)
  std::int64_t pairs = 0;                // sum of n (n + 1) / 2 (causal attention pairs j <= i)

  // Adds one forward's spike counts; `lengths` are the batch's n per row. Throws Error when a layer of
  // energy_layers() is missing from `spikes`.
  void add(const std::vector<snn::LayerSpikes>& spikes, const std::vector<int>& lengths);
  void add(const SpikeTotals& other);
  // Total spikes of a layer; throws Error for an unknown name.
  std::int64_t count(const std::string& layer) const;
  const snn::LayerSpikes& layer(const std::string& name) const;
};

// Throws UsageError unless `encoder` is one whose spikes this report can account for ("spikegtr_atf"): a DNN
// encoder (gtr_dnn, gtr_dnn_wide) has no spikes; the other spiking ablations have different layers.
void require_energy_encoder(const std::string& encoder);

// An ActorNet that forwards to `inner` (not owned) and, on every act_logits(), runs inner's counting forward
// (the training forward, which records spikes; not the fast path) and accumulates its spike totals. The logits
// equal the fast path's up to summation order (~1e-7), so greedy actions match `casrl eval` except at exact ties.
class SpikeCountingActor final : public snn::ActorNet<float> {
 public:
  explicit SpikeCountingActor(snn::ActorNet<float>& inner);
  std::string encoder() const override { return inner_->encoder(); }
  int n_actions() const override { return inner_->n_actions(); }
  snn::ParamSet<float>& params() override { return inner_->params(); }
  const snn::ParamSet<float>& params() const override { return inner_->params(); }
  void init(SplitMix64& rng) override { inner_->init(rng); }
  void forward(const snn::Batch<float>& batch, std::vector<float>& logits) override { inner_->forward(batch, logits); }
  void backward(const std::vector<float>& dlogits) override { inner_->backward(dlogits); }
  std::vector<snn::LayerSpikes> spike_counts() const override { return inner_->spike_counts(); }
  void act_logits(const snn::Batch<float>& batch, std::vector<float>& logits) override;
  void params_changed() override { inner_->params_changed(); }

  const SpikeTotals& totals() const { return totals_; }
  void reset_totals() { totals_ = SpikeTotals{}; }

 private:
  snn::ActorNet<float>* inner_;
  SpikeTotals totals_;
};

// Runs one episode of a test case with `policy` controlling every agent (the CLI passes eval::run_case with the
// chosen protocol; rl does not depend on the eval component).
using EpisodeRunner = std::function<void(const sim::TestCase&, sim::Policy&)>;

// Runs the first `max_cases` cases (all if <= 0 or more than there are), greedy, every agent on the policy, and
// returns the spike totals of every decision. `actor` must be a spikegtr_atf actor (require_energy_encoder).
SpikeTotals collect_spikes(snn::ActorNet<float>& actor, const std::vector<sim::TestCase>& cases, int max_cases,
                           const EpisodeRunner& run_episode);

struct EnergyCosts {
  double ac_pj = 0.9;   // accumulate (spec §8)
  double mac_pj = 4.6;  // multiply-accumulate (0.9 + 3.7)
};

// One row of synaptic operations. `ops` is the total over all decisions (divide by decisions for per decision).
struct OpRow {
  std::string name;     // e.g. "kv  W_kv.emb"
  std::string input;    // what drives it, e.g. "emb spikes"
  bool mac = false;     // MAC (real-valued input) or AC (spike input)
  std::string formula;  // how ops was counted, e.g. "emb spikes x 2I"
  double ops = 0;
};

// Alternative conventions, each given as the SNN total it would give (pJ per decision).
struct EnergyVariant {
  std::string what;
  double snn_pj_per_decision = 0;
};

struct EnergyReport {
  snn::ActorConfig config;
  EnergyCosts costs;
  std::vector<snn::LayerSpikes> rates;  // per layer: count, slots, rate() = count / slots
  std::vector<OpRow> snn;
  std::vector<OpRow> dnn;
  std::int64_t decisions = 0, positions = 0, pairs = 0;
  double snn_ac = 0, snn_mac = 0, dnn_mac = 0;  // totals over all decisions
  std::vector<EnergyVariant> variants;

  double snn_pj() const { return costs.ac_pj * snn_ac + costs.mac_pj * snn_mac; }  // total
  double dnn_pj() const { return costs.mac_pj * dnn_mac; }
  double snn_pj_per_decision() const;
  double dnn_pj_per_decision() const;
  double ratio() const;  // SNN / DNN
};

// The accounting (pure; see energy_conventions()). Throws Error when a layer is missing or decisions == 0.
EnergyReport energy_report(const snn::ActorConfig& cfg, const SpikeTotals& totals, const EnergyCosts& costs = {});

// The counting conventions, one per line, as printed with every report.
std::vector<std::string> energy_conventions(const snn::ActorConfig& cfg);

// Widths of the DNN counterpart (the "gtr_dnn_wide" actor: GTrMeanActor at the SNN's E, M, A, F, heads, Dh).
std::string dnn_description(const snn::ActorConfig& cfg);

// Paper Table / §IV-C: SNN energy = 57 % of the DNN's; not reproducible from the reference code (spec §8).
inline constexpr double kPaperSnnOverDnn = 0.57;

// Plain-text report: rates, SNN and DNN operation tables, totals, ratio next to the paper's 57 %, variants and
// conventions. `title` is printed first.
std::string format_energy_report(const EnergyReport& r, const std::string& title);

}  // namespace casrl::rl
