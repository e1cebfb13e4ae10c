#include "rl/energy.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "rl/snn_policy.h"

namespace casrl::rl {

namespace {

double d(std::int64_t v) { return static_cast<double>(v); }

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

}  // namespace

const std::vector<std::string>& energy_layers() {
  static const std::vector<std::string> k{"emb", "kv",  "q",   "att", "a1",  "g1r", "g1z",  "g1h",  "o1",
                                          "m1",  "m2",  "g2r", "g2z", "g2h", "o2",  "atf", "host", "fc2"};
  return k;
}

// ---------------------------------------------------------------------------------------------------------------
// SpikeTotals

void SpikeTotals::add(const std::vector<snn::LayerSpikes>& spikes, const std::vector<int>& lengths) {
  const auto& names = energy_layers();
  if (layers.empty()) {
    for (const auto& n : names) {
      snn::LayerSpikes l;
      l.layer = n;
      layers.push_back(l);
    }
  }
  for (std::size_t k = 0; k < names.size(); ++k) {
    const auto it = std::find_if(spikes.begin(), spikes.end(),
                                 [&](const snn::LayerSpikes& s) { return s.layer == names[k]; });
    if (it == spikes.end()) {
      throw Error("energy: the actor reported no spike count for layer '" + names[k] +
                  "' (energy accounting needs the spikegtr_atf actor's layers " + join(names) + ")");
    }
    layers[k].count += it->count;
    layers[k].slots += it->slots;
  }
  for (int n : lengths) {
    positions += n;
    pairs += static_cast<std::int64_t>(n) * (n + 1) / 2;
  }
  decisions += static_cast<std::int64_t>(lengths.size());
}

void SpikeTotals::add(const SpikeTotals& other) {
  if (other.layers.empty()) return;
  if (layers.empty()) {
    *this = other;
    return;
  }
  for (std::size_t k = 0; k < layers.size(); ++k) {
    layers[k].count += other.layers[k].count;
    layers[k].slots += other.layers[k].slots;
  }
  decisions += other.decisions;
  positions += other.positions;
  pairs += other.pairs;
}

const snn::LayerSpikes& SpikeTotals::layer(const std::string& name) const {
  for (const auto& l : layers) {
    if (l.layer == name) return l;
  }
  throw Error("energy: no spike total for layer '" + name + "'");
}

std::int64_t SpikeTotals::count(const std::string& name) const { return layer(name).count; }

// ---------------------------------------------------------------------------------------------------------------
// Collection

void require_energy_encoder(const std::string& encoder) {
  if (encoder == "spikegtr_atf") return;
  if (encoder == "gtr_dnn" || encoder == "gtr_dnn_wide") {
    throw UsageError("energy needs a spiking actor: this checkpoint's actor is the non-spiking DNN encoder '" +
                     encoder + "' (its cost is the DNN column of a spikegtr_atf report)");
  }
  throw UsageError("energy accounting is implemented for the CASRL spiking actor 'spikegtr_atf' only; this "
                   "checkpoint's actor encoder is '" + encoder + "'");
}

SpikeCountingActor::SpikeCountingActor(snn::ActorNet<float>& inner) : inner_(&inner) {}

void SpikeCountingActor::act_logits(const snn::Batch<float>& batch, std::vector<float>& logits) {
  inner_->forward(batch, logits);  // the training forward records the spikes; the fast path does not
  totals_.add(inner_->spike_counts(), batch.lengths);
}

SpikeTotals collect_spikes(snn::ActorNet<float>& actor, const std::vector<sim::TestCase>& cases, int max_cases,
                           const EpisodeRunner& run_episode) {
  require_energy_encoder(actor.encoder());
  SpikeCountingActor counting(actor);
  SnnPolicyOptions po;  // greedy, evaluation normalisation, every other agent observed
  SnnPolicy policy(counting, po);
  const std::size_t n = (max_cases <= 0) ? cases.size() : std::min(cases.size(), static_cast<std::size_t>(max_cases));
  for (std::size_t i = 0; i < n; ++i) run_episode(cases[i], policy);
  return counting.totals();
}

// ---------------------------------------------------------------------------------------------------------------
// Accounting

double EnergyReport::snn_pj_per_decision() const { return decisions > 0 ? snn_pj() / d(decisions) : 0.0; }
double EnergyReport::dnn_pj_per_decision() const { return decisions > 0 ? dnn_pj() / d(decisions) : 0.0; }
double EnergyReport::ratio() const { return dnn_pj() > 0 ? snn_pj() / dnn_pj() : 0.0; }

std::string dnn_description(const snn::ActorConfig& c) {
  return fmt::format("GTr DNN of the SNN's widths (encoder gtr_dnn_wide: E {}, {} heads x {}, MLP {}, fc1 {}, fc2 {}, "
                     "{} actions; raw host state into fc2, no host encoder), not the reference's 256-wide "
                     "GTrMeanActor (spec 6.8 item 11)",
                     c.emb, c.heads, c.head_dim, c.mlp_hidden, c.atf, c.fc2, c.n_actions);
}

EnergyReport energy_report(const snn::ActorConfig& cfg, const SpikeTotals& t, const EnergyCosts& costs) {
  snn::validate(cfg);
  if (t.decisions <= 0) throw Error("energy: no decisions were recorded");
  EnergyReport r;
  r.config = cfg;
  r.costs = costs;
  for (const auto& name : energy_layers()) r.rates.push_back(t.layer(name));
  r.decisions = t.decisions;
  r.positions = t.positions;
  r.pairs = t.pairs;

  const double T = cfg.T, E = cfg.emb, I = cfg.inner(), Dh = cfg.head_dim, M = cfg.mlp_hidden, A = cfg.atf,
               O = cfg.host_hidden, F = cfg.fc2, K = cfg.n_actions;
  const double D = d(t.decisions), P = d(t.positions), Pr = d(t.pairs);
  auto c = [&](const char* layer) { return d(t.count(layer)); };
  const double window = P > 0 ? Pr / P : 0.0;  // mean causal window (keys per query)

  auto ac = [&](std::string name, std::string input, std::string formula, double ops) {
    r.snn.push_back({std::move(name), std::move(input), false, std::move(formula), ops});
  };
  auto mac = [&](std::string name, std::string input, std::string formula, double ops) {
    r.snn.push_back({std::move(name), std::move(input), true, std::move(formula), ops});
  };
  // SNN, summed over the T steps.
  mac("embed   W_e X (7->E)", "normalised other-agent states (real)", "T x positions x 7E", T * P * 7 * E);
  ac("kv      W_kv e (E->2I)", "emb spikes", "emb x 2I", c("emb") * 2 * I);
  ac("q       W_q e (E->I)", "emb spikes", "emb x I", c("emb") * I);
  ac("Q.K^T   (causal pairs)", "Q spikes; K spikes as weights", "q x pairs/positions", c("q") * window);
  ac("S_A.V   (causal pairs)", "attention-map spikes; V spikes", "att x Dh", c("att") * Dh);
  mac("proj    W_p u (I->E)", "u = V running mean x 1/(i+1) (real)", "T x positions x IE", T * P * I * E);
  ac("gate1   W_r,W_z,W_g a1", "a1 spikes", "a1 x 3E", c("a1") * 3 * E);
  ac("gate1   U_r,U_z e", "emb spikes", "emb x 2E", c("emb") * 2 * E);
  ac("gate1   U_g (r*e)", "r AND emb spikes (bound)", "min(g1r, emb) x E", std::min(c("g1r"), c("emb")) * E);
  ac("mlp1    W_m1 o1 (E->M)", "o1 spikes", "o1 x M", c("o1") * M);
  ac("mlp2    W_m2 m1 (M->E)", "m1 spikes", "m1 x E", c("m1") * E);
  ac("gate2   W_r,W_z,W_g m2", "m2 spikes", "m2 x 3E", c("m2") * 3 * E);
  ac("gate2   U_r,U_z o1", "o1 spikes", "o1 x 2E", c("o1") * 2 * E);
  ac("gate2   U_g (r*o1)", "r AND o1 spikes (bound)", "min(g2r, o1) x E", std::min(c("g2r"), c("o1")) * E);
  ac("atf     W_atf o2 (E->A)", "o2 spikes, every valid position", "o2 x A", c("o2") * A);
  mac("host    W_h h (4->O)", "normalised host state (real)", "T x decisions x 4O", T * D * 4 * O);
  ac("fc2     W_fc2 [host;atf]", "host + atf spikes", "(host + atf) x F", (c("host") + c("atf")) * F);
  mac("out     W_o f (F->K)", "fc2 spikes (counted as real, spec 8)", "T x decisions x FK", T * D * F * K);
  for (const auto& row : r.snn) (row.mac ? r.snn_mac : r.snn_ac) += row.ops;

  // DNN of the same widths, one pass, every operation a MAC.
  auto dmac = [&](std::string name, std::string formula, double ops) {
    r.dnn.push_back({std::move(name), "real", true, std::move(formula), ops});
  };
  dmac("embed   7->E", "positions x 7E", P * 7 * E);
  dmac("kv      E->2I", "positions x 2EI", P * 2 * E * I);
  dmac("q       E->I", "positions x EI", P * E * I);
  dmac("Q.K^T   (causal pairs)", "pairs x I", Pr * I);
  dmac("A.V     (causal pairs)", "pairs x I", Pr * I);
  dmac("proj    I->E", "positions x IE", P * I * E);
  dmac("gate1   6 x (E->E)", "positions x 6E^2", P * 6 * E * E);
  dmac("mlp1    E->M", "positions x EM", P * E * M);
  dmac("mlp2    M->E", "positions x ME", P * M * E);
  dmac("gate2   6 x (E->E)", "positions x 6E^2", P * 6 * E * E);
  dmac("fc1     E->A (pooled)", "decisions x EA", D * E * A);
  dmac("fc2     (4+A)->F", "decisions x (4+A)F", D * (4 + A) * F);
  dmac("out     F->K", "decisions x FK", D * F * K);
  for (const auto& row : r.dnn) r.dnn_mac += row.ops;

  // Alternative conventions (SNN pJ per decision under each, everything else unchanged).
  const double base = r.snn_pj();
  auto variant = [&](std::string what, double total_pj) { r.variants.push_back({std::move(what), total_pj / D}); };
  const double const_in = (T - 1) / T * (T * P * 7 * E + T * D * 4 * O);
  variant("embedding and host currents computed once per decision (their input is the same at every step)",
          base - costs.mac_pj * const_in);
  variant("output layer counted as ACs on fc2 spikes (fc2 x K) instead of MACs",
          base - costs.mac_pj * T * D * F * K + costs.ac_pj * c("fc2") * K);
  variant("Q.K^T counted dense (T x I x pairs ACs, every head/pair/feature at every step)",
          base + costs.ac_pj * (T * I * Pr - c("q") * window));
  variant("attention products Q.K^T and S_A.V not counted", base - costs.ac_pj * (c("q") * window + c("att") * Dh));
  variant("U_g input r*x bounded by all r spikes (g1r, g2r) instead of min(r, x)",
          base + costs.ac_pj * E * (c("g1r") - std::min(c("g1r"), c("emb")) + c("g2r") - std::min(c("g2r"), c("o1"))));
  return r;
}

std::vector<std::string> energy_conventions(const snn::ActorConfig& cfg) {
  return {
      "A decision is one agent at one environment step (one actor batch row); every agent of every case runs the "
      "greedy policy; totals are summed over all decisions, then divided by their number. n = other agents seen "
      "(N-1 in the test cases); positions = sum n, pairs = sum n(n+1)/2 (causal j <= i).",
      fmt::format("Firing rate = spikes / slots (spec 8), slots = neurons x valid positions (x heads x pairs for "
                  "att; x decisions for atf, host, fc2) x T = {} steps.", cfg.T),
      "SNN AC layers (spike input): ops = sum over the T steps of (incoming spikes x fan-out); T multiplies through "
      "the spike totals. 0.9 pJ each.",
      "SNN MAC layers (real input), in x out per position (or per decision) per step, times T: embedding 7->E "
      "(normalised states), attention projection I->E (its input u is the per-head running mean of V spikes scaled "
      "by 1/(i+1), real), host 4->O, and the output F->K (spec 8 lists the output head as real-valued; as ACs on fc2 "
      "spikes see the variants). 4.6 pJ each.",
      "Attention products, Spikformer-style: dense product size x firing rate of the spiking left operand, per step, "
      "causal pairs only (masked entries are never computed). Q.K^T = rate_q x T x I x pairs = q spikes x "
      "pairs/positions (exact if Q fires evenly over positions); S_A.V = rate_att x T x I x pairs = att spikes x Dh "
      "(exact: each attention-map spike adds one Dh-wide V row). Both are ACs (binary operands); the 1/sqrt(Dh) and "
      "1/(i+1) scalings are not counted.",
      "Gates: W_r, W_z, W_g are driven by the y spikes (a1 / m2: 3E fan-out), U_r, U_z by the x spikes (emb / o1: "
      "2E); U_g's input r*x is counted as min(r spikes, x spikes) x E, an upper bound of the r*x spikes. The "
      "elementwise output (1-z)x + z h is not counted.",
      "ATF: W_atf acts on the o2 spikes of every valid position (o2 x A ACs; the sum over positions is in the "
      "total); fc2: (host + ATF spikes) x F ACs.",
      "Ignored everywhere: biases (including b_g of both gates and the ATF bias added n times), neuron updates "
      "(leak, reset, threshold), current additions, softmax/arg-max.",
      "DNN: one pass (no T), every operation a MAC at 4.6 pJ: per valid position embedding 7E, KV 2EI, Q EI, proj IE, "
      "gates 2 x 6E^2, MLP EM + ME; per causal pair I (Q.K^T) + I (A.V); per decision fc1 EA on the mean-pooled "
      "vector, fc2 (4+A)F, out FK. LayerNorm, softmax, activations, gate products and pooling adds are not counted. "
      "Same decisions, positions and pairs as the SNN run.",
      "Paper (IV-C): SNN = 57 % of the DNN. The reference has no energy code and its conventions (T, attention) are "
      "not recoverable, so 57 % is not reproducible from code (spec 8); the variants show how far each choice moves "
      "our number.",
  };
}

std::string format_energy_report(const EnergyReport& r, const std::string& title) {
  const double D = d(r.decisions);
  const auto& c = r.config;
  std::string s = title + "\n";
  s += fmt::format("SNN spikegtr_atf: E {}, {} heads x {} (I {}), MLP {}, ATF {}, host {}, fc2 {}, {} actions, T {}\n",
                   c.emb, c.heads, c.head_dim, c.inner(), c.mlp_hidden, c.atf, c.host_hidden, c.fc2, c.n_actions, c.T);
  s += "DNN: " + dnn_description(c) + "\n";
  s += fmt::format("decisions {} | mean n {:.3f} | positions {} | attention pairs {}\n\n", r.decisions,
                   D > 0 ? d(r.positions) / D : 0.0, r.positions, r.pairs);

  s += "Firing rates (spikes / slots)\n";
  s += fmt::format("  {:<6} {:>14} {:>14} {:>8}\n", "layer", "spikes", "slots", "rate");
  for (const auto& l : r.rates) s += fmt::format("  {:<6} {:>14} {:>14} {:>8.4f}\n", l.layer, l.count, l.slots, l.rate());

  auto table = [&](const char* head, const std::vector<OpRow>& rows, bool with_input) {
    s += fmt::format("\n{}\n", head);
    s += fmt::format("  {:<26} {:<4} {:>14} {:>14}  {}\n", "operation", "kind", "ops/decision", "pJ/decision",
                     with_input ? "count (input)" : "count");
    for (const auto& row : rows) {
      const double pj = (row.mac ? r.costs.mac_pj : r.costs.ac_pj) * row.ops / D;
      s += fmt::format("  {:<26} {:<4} {:>14.1f} {:>14.1f}  {}{}\n", row.name, row.mac ? "MAC" : "AC", row.ops / D, pj,
                       row.formula, with_input ? " (" + row.input + ")" : std::string());
    }
  };
  table("SNN operations (summed over the T steps)", r.snn, true);
  table("DNN operations (one pass)", r.dnn, false);

  s += fmt::format("\nSNN: {:.1f} AC x {} pJ + {:.1f} MAC x {} pJ = {:.1f} pJ per decision\n", r.snn_ac / D,
                   r.costs.ac_pj, r.snn_mac / D, r.costs.mac_pj, r.snn_pj_per_decision());
  s += fmt::format("DNN: {:.1f} MAC per decision = {:.1f} pJ per decision\n", r.dnn_mac / D, r.dnn_pj_per_decision());
  s += fmt::format("SNN / DNN = {:.1f} %   (paper: {:.0f} %, not reproducible from code, spec 8)\n", 100.0 * r.ratio(),
                   100.0 * kPaperSnnOverDnn);

  s += "\nOther conventions (SNN pJ per decision -> SNN / DNN)\n";
  for (const auto& v : r.variants) {
    const double dnn = r.dnn_pj_per_decision();
    s += fmt::format("  {:>12.1f} pJ -> {:5.1f} %  {}\n", v.snn_pj_per_decision, dnn > 0 ? 100.0 * v.snn_pj_per_decision / dnn : 0.0,
                     v.what);
  }
  s += "\nCounting conventions\n";
  for (const auto& line : energy_conventions(c)) s += "  - " + line + "\n";
  return s;
}

}  // namespace casrl::rl
