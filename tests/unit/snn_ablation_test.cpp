// The encoder ablations of spec §6.7: parameter counts, padding invariance, float vs double, gradient checks.
// Spiking networks are not differentiable by finite differences. Their backward is checked (a) on a tiny case whose
// gradient is derived by hand below, and (b) against forward-mode differentiation of an independent, naive
// re-implementation written from the spec: dual numbers whose spike functions return the step value with the
// surrogate as derivative. Forward mode and reverse mode then apply the chain rule to the same local derivatives, so
// the directional derivative must equal grad . direction exactly (up to rounding).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <numbers>
#include <string>
#include <tuple>
#include <vector>

#include "core/error.h"
#include "core/rng.h"
#include "snn/ablation_actors.h"
#include "snn/actor.h"
#include "snn/net.h"
#include "snn_net_test_util.h"
#include "snn_test_util.h"

using casrl::SplitMix64;
using casrl::snn::AblationActor;
using casrl::snn::ActorConfig;
using casrl::snn::Batch;
using snn_net_test::uz;

namespace {

// ---------------------------------------------------------------------------------------------------------------
// Dual numbers with surrogate spike functions.

struct Dual {
  double v = 0, d = 0;
};
Dual operator+(Dual a, Dual b) { return {a.v + b.v, a.d + b.d}; }
Dual operator-(Dual a, Dual b) { return {a.v - b.v, a.d - b.d}; }
Dual operator*(Dual a, Dual b) { return {a.v * b.v, a.d * b.v + a.v * b.d}; }
Dual operator*(double a, Dual b) { return {a * b.v, a * b.d}; }
Dual one_minus(Dual a) { return {1.0 - a.v, -a.d}; }

enum class Fn { R, S, G };
Dual spike(Fn k, Dual x) {
  // README §3: R fires on v > 0.5 with a rectangular window 0 < v < 1; S and G fire on v >= 0.
  if (k == Fn::R) return {x.v > 0.5 ? 1.0 : 0.0, std::abs(x.v - 0.5) < 0.5 ? x.d : 0.0};
  if (k == Fn::S) {
    const double sg = 1.0 / (1.0 + std::exp(-4.0 * x.v));
    return {x.v >= 0 ? 1.0 : 0.0, 4.0 * sg * (1.0 - sg) * x.d};
  }
  return {x.v >= 0 ? 1.0 : 0.0, 2.0 / std::sqrt(std::numbers::pi) * std::exp(-4.0 * x.v * x.v) * x.d};
}

using Vec = std::vector<Dual>;

// Parameter tensors as duals; one tensor (or none) carries a tangent.
struct RefParams {
  std::map<std::string, Vec> t;
  std::map<std::string, std::vector<int>> shape;
  bool has(const std::string& n) const { return t.count(n) > 0; }
};

RefParams ref_params(const casrl::snn::ParamSet<double>& ps, const std::string& seeded = "",
                     const std::vector<double>& dir = {}) {
  RefParams r;
  for (const auto& p : ps.all()) {
    Vec v(p.size());
    for (std::size_t k = 0; k < p.size(); ++k) v[k] = {p.value[k], p.name == seeded ? dir[k] : 0.0};
    r.t[p.name] = v;
    r.shape[p.name] = p.shape;
  }
  return r;
}

// W x (+ b) with W = name.weight [out, in] row-major.
Vec lin(const RefParams& p, const std::string& name, const Vec& x) {
  const Vec& w = p.t.at(name + ".weight");
  const int out = p.shape.at(name + ".weight")[0], in = p.shape.at(name + ".weight")[1];
  REQUIRE(static_cast<int>(x.size()) == in);
  Vec y(uz(out));
  for (int o = 0; o < out; ++o) {
    Dual s;
    for (int i = 0; i < in; ++i) s = s + w[uz(o * in + i)] * x[uz(i)];
    if (p.has(name + ".bias")) s = s + p.t.at(name + ".bias")[uz(o)];
    y[uz(o)] = s;
  }
  return y;
}

Vec add(const Vec& a, const Vec& b) {
  Vec c(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) c[i] = a[i] + b[i];
  return c;
}
Vec mul(const Vec& a, const Vec& b) {
  Vec c(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) c[i] = a[i] * b[i];
  return c;
}

// Reset neuron: v <- lam v (1 - s) + c on the previous state (zero at the first step), s = spike(v).
void neuron(Fn k, double lam, bool first, const Vec& c, Vec& v, Vec& s) {
  if (first) {
    v.assign(c.size(), Dual{});
    s.assign(c.size(), Dual{});
  }
  for (std::size_t i = 0; i < c.size(); ++i) {
    v[i] = first ? c[i] : lam * (v[i] * one_minus(s[i])) + c[i];
    s[i] = spike(k, v[i]);
  }
}

// Head H of spec §6.7 for one sample; cur[t] is the fc1 current at step t.
Vec ref_head(const RefParams& p, const std::vector<Vec>& cur, const Vec& host, int T) {
  Vec av, as, hv, hs, fv, fs, out;
  const Vec ch = lin(p, "actor.host", host);
  for (int t = 0; t < T; ++t) {
    neuron(Fn::R, 0.5, t == 0, cur[uz(t)], av, as);
    neuron(Fn::R, 0.5, t == 0, ch, hv, hs);
    Vec fin = hs;
    fin.insert(fin.end(), as.begin(), as.end());
    neuron(Fn::R, 0.5, t == 0, lin(p, "actor.fc2", fin), fv, fs);
    const Vec o = lin(p, "actor.out", fs);
    if (t == 0) {
      out = o;
    } else {
      for (std::size_t i = 0; i < o.size(); ++i) out[i] = 0.5 * out[i] + o[i];  // leaky, no reset
    }
  }
  return out;
}

// One sample's inputs as duals.
struct RefSample {
  Vec host;
  std::vector<Vec> rows;  // the n valid rows
};

// §6.7.3: LIF embedding with leak, ATF sum of per-agent currents (the bias once per agent), head H.
Vec ref_atf_only(const RefParams& p, const RefSample& x, int T) {
  const std::size_t n = x.rows.size();
  const int A = p.shape.at("actor.fc1.weight")[0];
  std::vector<Vec> ce(n), v(n), s(n), cur(uz(T));
  for (std::size_t i = 0; i < n; ++i) ce[i] = lin(p, "actor.enc.embed", x.rows[i]);
  for (int t = 0; t < T; ++t) {
    cur[uz(t)].assign(uz(A), Dual{});
    for (std::size_t i = 0; i < n; ++i) {
      neuron(Fn::R, 0.5, t == 0, ce[i], v[i], s[i]);
      cur[uz(t)] = add(cur[uz(t)], lin(p, "actor.fc1", s[i]));
    }
  }
  return ref_head(p, cur, x.host, T);
}

// §6.7.1: stateless spiking LSTM over n' = max(n, 1) rows (the padding row at n = 0), readout after row n'-1.
Vec ref_spike_lstm(const RefParams& p, const RefSample& x, int T) {
  const int H = p.shape.at("actor.enc.lstm.weight_hh")[1];
  std::vector<Vec> rows = x.rows;
  if (rows.empty()) rows.push_back(Vec{{-2, 0}, {-2, 0}, {0, 0}, {0, 0}, {-0.5, 0}, {0, 0}, {9, 0}});
  Vec h(uz(H)), c(uz(H));
  RefParams ih, hh;  // the two Linear maps of the cell
  ih.t["l.weight"] = p.t.at("actor.enc.lstm.weight_ih");
  ih.t["l.bias"] = p.t.at("actor.enc.lstm.bias_ih");
  ih.shape["l.weight"] = p.shape.at("actor.enc.lstm.weight_ih");
  hh.t["l.weight"] = p.t.at("actor.enc.lstm.weight_hh");
  hh.t["l.bias"] = p.t.at("actor.enc.lstm.bias_hh");
  hh.shape["l.weight"] = p.shape.at("actor.enc.lstm.weight_hh");
  for (const Vec& row : rows) {
    const Vec u = add(lin(ih, "l", row), lin(hh, "l", h));
    for (int r = 0; r < H; ++r) {
      const Dual gi = spike(Fn::G, u[uz(r)]), gf = spike(Fn::G, u[uz(H + r)]), gg = spike(Fn::G, u[uz(2 * H + r)]),
                 go = spike(Fn::G, u[uz(3 * H + r)]);
      c[uz(r)] = gf * c[uz(r)] + gi * gg;
      h[uz(r)] = go * c[uz(r)];
    }
  }
  const Vec cur = lin(p, "actor.fc1", h);
  return ref_head(p, std::vector<Vec>(uz(T), cur), x.host, T);
}

// Spiking gating unit (Eq. 10), weights name.{Wr,...}.weight without bias, name.bg.
Vec ref_gate(const RefParams& p, const std::string& name, const Vec& x, const Vec& y) {
  auto mv = [&](const char* m, const Vec& v) { return lin(p, name + "." + m, v); };
  const Vec rp = add(mv("Wr", y), mv("Ur", x));
  Vec zp = add(mv("Wz", y), mv("Uz", x));
  const Vec& bg = p.t.at(name + ".bg");
  for (std::size_t i = 0; i < zp.size(); ++i) zp[i] = zp[i] - bg[i];
  Vec r(rp.size()), z(zp.size());
  for (std::size_t i = 0; i < r.size(); ++i) {
    r[i] = spike(Fn::G, rp[i]);
    z[i] = spike(Fn::G, zp[i]);
  }
  const Vec hp = add(mv("Wg", y), mv("Ug", mul(r, x)));
  Vec o(x.size());
  for (std::size_t i = 0; i < o.size(); ++i) o[i] = one_minus(z[i]) * x[i] + z[i] * spike(Fn::G, hp[i]);
  return o;
}

// §6.7.2 with §6.2 steps 1-6 (README §4), per sample and step, every neuron literally.
Vec ref_spikegtr_mean(const RefParams& p, const RefSample& x, int T, int heads) {
  const int n = static_cast<int>(x.rows.size());
  const int I = p.shape.at("actor.enc.q.weight")[0], Dh = I / heads, E = p.shape.at("actor.enc.embed.weight")[0];
  const double scale = 1.0 / std::sqrt(static_cast<double>(Dh));
  std::vector<Vec> ce(uz(n)), ev(uz(n)), es(uz(n)), kvv(uz(n)), kvs(uz(n)), qv(uz(n)), qs(uz(n)), a1v(uz(n)), a1s(uz(n)),
      m1v(uz(n)), m1s(uz(n)), m2v(uz(n)), m2s(uz(n));
  std::map<std::tuple<int, int, int>, Dual> attv, atts;  // (head, i, j <= i)
  std::vector<Vec> cur(uz(T));
  for (int i = 0; i < n; ++i) ce[uz(i)] = lin(p, "actor.enc.embed", x.rows[uz(i)]);
  for (int t = 0; t < T; ++t) {
    const bool first = t == 0;
    for (int i = 0; i < n; ++i) {
      neuron(Fn::R, 1.0, first, ce[uz(i)], ev[uz(i)], es[uz(i)]);
      neuron(Fn::S, 1.0, first, lin(p, "actor.enc.kv", es[uz(i)]), kvv[uz(i)], kvs[uz(i)]);
      neuron(Fn::S, 1.0, first, lin(p, "actor.enc.q", es[uz(i)]), qv[uz(i)], qs[uz(i)]);
    }
    Vec mean(uz(E));
    for (int i = 0; i < n; ++i) {
      Vec u(uz(I));
      for (int h = 0; h < heads; ++h) {
        for (int j = 0; j <= i; ++j) {
          Dual sc;
          for (int d = 0; d < Dh; ++d) sc = sc + qs[uz(i)][uz(h * Dh + d)] * kvs[uz(j)][uz(h * Dh + d)];
          sc = scale * sc;
          Dual& v = attv[{h, i, j}];
          Dual& s = atts[{h, i, j}];
          v = first ? sc : v * one_minus(s) + sc;
          s = spike(Fn::S, v);
          for (int d = 0; d < Dh; ++d) u[uz(h * Dh + d)] = u[uz(h * Dh + d)] + s * kvs[uz(j)][uz(I + h * Dh + d)];
        }
      }
      for (auto& e : u) e = (1.0 / (i + 1)) * e;
      neuron(Fn::R, 1.0, first, lin(p, "actor.enc.proj", u), a1v[uz(i)], a1s[uz(i)]);
      const Vec o1 = ref_gate(p, "actor.enc.gate1", es[uz(i)], a1s[uz(i)]);
      neuron(Fn::R, 1.0, first, lin(p, "actor.enc.mlp1", o1), m1v[uz(i)], m1s[uz(i)]);
      neuron(Fn::R, 1.0, first, lin(p, "actor.enc.mlp2", m1s[uz(i)]), m2v[uz(i)], m2s[uz(i)]);
      mean = add(mean, ref_gate(p, "actor.enc.gate2", o1, m2s[uz(i)]));
    }
    for (auto& e : mean) e = (n > 0 ? 1.0 / n : 0.0) * e;
    cur[uz(t)] = lin(p, "actor.fc1", mean);
  }
  return ref_head(p, cur, x.host, T);
}

using RefNet = std::function<Vec(const RefParams&, const RefSample&)>;

// The batch as dual samples; `hdir` / `odir` (if given) are tangents of host / other.
std::vector<RefSample> ref_samples(const Batch<double>& b, const std::vector<double>* hdir = nullptr,
                                   const std::vector<double>* odir = nullptr) {
  std::vector<RefSample> out(uz(b.B));
  for (int s = 0; s < b.B; ++s) {
    for (int k = 0; k < 4; ++k) out[uz(s)].host.push_back({b.host[uz(4 * s + k)], hdir ? (*hdir)[uz(4 * s + k)] : 0.0});
    for (int i = 0; i < b.lengths[uz(s)]; ++i) {
      Vec row;
      for (int k = 0; k < 7; ++k) {
        const std::size_t idx = (uz(b.offsets[uz(s)]) + uz(i)) * 7 + uz(k);
        row.push_back({b.other[idx], odir ? (*odir)[idx] : 0.0});
      }
      out[uz(s)].rows.push_back(row);
    }
  }
  return out;
}

// Runs the reference on every sample: L = sum w . logits as a dual.
Dual ref_loss(const RefNet& net, const RefParams& p, const std::vector<RefSample>& xs, const std::vector<double>& w,
              std::vector<double>* logits = nullptr) {
  Dual L;
  if (logits) logits->clear();
  for (std::size_t s = 0; s < xs.size(); ++s) {
    const Vec y = net(p, xs[s]);
    for (std::size_t k = 0; k < y.size(); ++k) {
      L = L + w[s * y.size() + k] * y[k];
      if (logits) logits->push_back(y[k].v);
    }
  }
  return L;
}

// Compares the actor's forward with the reference, and its backward with the reference's directional derivatives:
// one random direction per parameter tensor and per input.
void check_against_reference(AblationActor<double>& net, const RefNet& ref, const Batch<double>& batch, SplitMix64& rng) {
  const int K = net.n_actions();
  const auto w = snn_net_test::random_weights(rng, uz(batch.B * K));
  std::vector<double> logits, dh, dob;
  net.forward(batch, logits);
  net.params().zero_grad();
  net.backward_inputs(w, &dh, &dob);
  const auto xs = ref_samples(batch);
  std::vector<double> ref_logits;
  ref_loss(ref, ref_params(net.params()), xs, w, &ref_logits);
  REQUIRE(ref_logits.size() == logits.size());
  for (std::size_t i = 0; i < logits.size(); ++i) REQUIRE(logits[i] == Approx(ref_logits[i]).margin(1e-11));
  int nonzero = 0;
  for (const auto& p : net.params().all()) {
    const auto dir = snn_net_test::random_weights(rng, p.size());
    const double fwd = ref_loss(ref, ref_params(net.params(), p.name, dir), xs, w).d;
    const double rev = snn_net_test::dot(p.grad, dir);
    INFO(p.name << ": reverse " << rev << " forward-mode " << fwd);
    CHECK(snn_net_test::rel_err(rev, fwd, 1e-8) < 1e-10);
    if (rev != 0.0) ++nonzero;
  }
  const auto hdir = snn_net_test::random_weights(rng, batch.host.size());
  const auto odir = snn_net_test::random_weights(rng, batch.other.size());
  const auto P = ref_params(net.params());
  const double fh = ref_loss(ref, P, ref_samples(batch, &hdir, nullptr), w).d;
  const double fo = ref_loss(ref, P, ref_samples(batch, nullptr, &odir), w).d;
  CHECK(snn_net_test::rel_err(snn_net_test::dot(dh, hdir), fh, 1e-8) < 1e-10);
  CHECK(snn_net_test::rel_err(snn_net_test::dot(dob, odir), fo, 1e-8) < 1e-10);
  CHECK(nonzero > 0);
}

ActorConfig small_config() {
  ActorConfig c;
  c.emb = 8;
  c.heads = 2;
  c.head_dim = 4;
  c.mlp_hidden = 6;
  c.atf = 7;
  c.host_hidden = 4;
  c.fc2 = 6;
  c.n_actions = 5;
  c.T = 3;
  c.gate_bias = 0.3;  // b_g = 2 would keep z at 0 and leave r, h without gradient (README §7)
  return c;
}

// Default init with a gain: wider weights make every spiking path active at these small widths.
void init_gain(casrl::snn::ParamSet<double>& ps, SplitMix64& rng, double gain) {
  ps.init_default(rng);
  for (auto& p : ps.all()) {
    if (p.init_lo == p.init_hi) continue;  // constants (b_g)
    for (auto& v : p.value) v *= gain;
  }
}

const char* const kSpiking[] = {"spikegtr_mean", "atf_only", "spike_lstm"};

RefNet reference_for(const std::string& enc, const ActorConfig& cfg) {
  if (enc == "spikegtr_mean") return [cfg](const RefParams& p, const RefSample& x) { return ref_spikegtr_mean(p, x, cfg.T, cfg.heads); };
  if (enc == "atf_only") return [cfg](const RefParams& p, const RefSample& x) { return ref_atf_only(p, x, cfg.T); };
  return [cfg](const RefParams& p, const RefSample& x) { return ref_spike_lstm(p, x, cfg.T); };
}

std::unique_ptr<AblationActor<double>> make_ablation(const std::string& enc, const ActorConfig& cfg) {
  std::unique_ptr<AblationActor<double>> a(dynamic_cast<AblationActor<double>*>(casrl::snn::make_actor<double>(enc, cfg).release()));
  REQUIRE(a != nullptr);
  return a;
}

}  // namespace

TEST_CASE("snn: ablation parameter counts at the paper widths match spec 6.7.7", "[snn][ablation]") {
  const auto paper = casrl::snn::actor_preset("paper");
  auto count = [&](const char* enc) { return casrl::snn::make_actor<float>(enc, paper)->params().count(); };
  // Spec totals include BaseNet's unused 11-entry logstd, which casrl does not keep.
  CHECK(count("spike_lstm") == 1472182 - 11);
  CHECK(count("atf_only") == 409270 - 11);
  CHECK(count("gtr_dnn") == 2074134 - 11);
  // SpikeGtr-mean: 5,656,758 registered + the 525,312 SpikeMLP parameters casrl keeps (defect 6.8.1), as CASRL's actor.
  CHECK(count("spikegtr_mean") == 5656758 - 11 + 525312);
  CHECK(count("spikegtr_mean") == casrl::snn::make_actor<float>("spikegtr_atf", paper)->params().count());
  const auto lstm_net = casrl::snn::make_actor<float>("spike_lstm", paper);
  const auto& lstm = lstm_net->params();
  CHECK(lstm.at("actor.enc.lstm.weight_ih").shape == std::vector<int>{2048, 7});
  CHECK(lstm.at("actor.enc.lstm.weight_hh").shape == std::vector<int>{2048, 512});
  CHECK(lstm.at("actor.enc.lstm.bias_hh").init_hi == Approx(1.0 / std::sqrt(512.0)));  // §6.7.1 init
  CHECK(lstm.at("actor.fc2.weight").shape == std::vector<int>{256, 544});
  const auto dnn_net = casrl::snn::make_actor<float>("gtr_dnn", paper);
  const auto& dnn = dnn_net->params();
  CHECK(dnn.at("actor.enc.embed.weight").shape == std::vector<int>{256, 7});
  CHECK(dnn.at("actor.enc.kv.weight").shape == std::vector<int>{2048, 256});
  CHECK(dnn.at("actor.fc1.weight").shape == std::vector<int>{256, 256});
  CHECK(dnn.at("actor.fc2.weight").shape == std::vector<int>{128, 260});
  CHECK(dnn.at("actor.out.weight").shape == std::vector<int>{11, 128});
  CHECK(dnn.find("actor.host.weight") < 0);
  // At the SNN's widths (spec 6.8 item 11) the trunk is 512 wide.
  CHECK(casrl::snn::make_actor<float>("gtr_dnn_wide", paper)->params().at("actor.enc.embed.weight").shape ==
        std::vector<int>{512, 7});
}

TEST_CASE("snn: SpikeGtr-mean has CASRL's encoder and head names with fc1 in place of atf", "[snn][ablation]") {
  const auto cfg = small_config();
  const auto names = casrl::snn::actor_param_names(cfg);
  const auto a = casrl::snn::make_actor<double>("spikegtr_mean", cfg);
  REQUIRE(a->params().size() == names.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    std::string expect = names[i];
    if (expect.rfind("actor.atf.", 0) == 0) expect = "actor.fc1." + expect.substr(10);
    CHECK(a->params()[i].name == expect);
  }
  ActorConfig frozen = cfg;
  frozen.freeze_spike_mlp = true;
  const auto f = casrl::snn::make_actor<double>("spikegtr_mean", frozen);
  for (const auto& p : f->params().all()) CHECK(p.trainable == (p.name.find(".mlp") == std::string::npos));
}

TEST_CASE("snn: make_actor rejects unknown encoders with the accepted list", "[snn][ablation]") {
  const auto encs = casrl::snn::actor_encoders();
  for (const char* e : {"spikegtr_atf", "spikegtr_mean", "atf_only", "spike_lstm", "gtr_dnn", "gtr_dnn_wide"}) {
    CHECK(std::find(encs.begin(), encs.end(), e) != encs.end());
    CHECK(casrl::snn::make_actor<float>(e, small_config())->encoder() == e);
  }
  try {
    (void)casrl::snn::make_actor<double>("spike_gru", small_config());
    FAIL("no exception");
  } catch (const casrl::UsageError& e) {
    const std::string msg = e.what();
    CHECK(msg.find("spike_gru") != std::string::npos);
    for (const auto& k : encs) CHECK(msg.find(k) != std::string::npos);
  }
}

TEST_CASE("snn: GTr DNN actor gradients match finite differences", "[snn][ablation][gtr_dnn]") {
  casrl::snn::GtrDnnConfig c;
  c.emb = 6;
  c.heads = 2;
  c.head_dim = 3;
  c.mlp_hidden = 5;
  c.fc1 = 4;
  c.fc2 = 3;
  c.n_actions = 4;
  c.gate_bias = 0.3;
  casrl::snn::GtrDnnActor<double> a(c);
  SplitMix64 rng(21);
  a.init(rng);
  for (auto& p : a.params().all()) {  // LayerNorm away from identity so its gradients are generic
    if (p.name.find(".ln") != std::string::npos) {
      for (auto& v : p.value) v += rng.uniform(-0.3, 0.3);
    }
  }
  auto batch = snn_test::random_batch_of<double>(rng, {5, 1, 3, 2});
  const auto w = snn_net_test::random_weights(rng, 4 * 4);
  const int checked = snn_net_test::check_finite_differences(a, batch, w, 1e-6);
  CHECK(static_cast<std::size_t>(checked) > a.params().count());
}

TEST_CASE("snn: GTr DNN actor ignores the rest of the batch", "[snn][ablation][gtr_dnn]") {
  auto a = make_ablation("gtr_dnn", small_config());
  SplitMix64 rng(4);
  a->init(rng);
  auto batch = snn_test::random_batch<double>(rng, 5, 4);
  std::vector<double> l1;
  a->forward(batch, l1);
  for (int s = 0; s < 5; ++s) {
    std::vector<double> l;
    a->forward(snn_net_test::single(batch, s), l);
    for (int k = 0; k < a->n_actions(); ++k) CHECK(l[uz(k)] == Approx(l1[uz(s * a->n_actions() + k)]).epsilon(1e-13));
  }
}

TEST_CASE("snn: spiking ablations match forward-mode surrogate differentiation of a naive reference", "[snn][ablation]") {
  const auto cfg = small_config();
  for (const char* enc : kSpiking) {
    SECTION(enc) {
      auto a = make_ablation(enc, cfg);
      SplitMix64 rng(100);
      init_gain(a->params(), rng, 1.5);
      auto batch = snn_test::random_batch_of<double>(rng, {4, 1, 3, 0, 2});  // n = 0 included: empty mean / empty sum / LSTM padding row
      check_against_reference(*a, reference_for(enc, cfg), batch, rng);
    }
  }
}

TEST_CASE("snn: spiking ablations: a sample's outputs and input gradients do not depend on the batch", "[snn][ablation]") {
  const auto cfg = small_config();
  for (const char* enc : kSpiking) {
    SECTION(enc) {
      auto a = make_ablation(enc, cfg);
      SplitMix64 rng(7);
      init_gain(a->params(), rng, 1.5);
      auto batch = snn_test::random_batch_of<double>(rng, {2, 5, 1, 3, 5, 4});
      const int K = a->n_actions();
      const auto w = snn_net_test::random_weights(rng, uz(6 * K));
      std::vector<double> l1, dh1, do1;
      a->forward(batch, l1);
      a->params().zero_grad();
      a->backward_inputs(w, &dh1, &do1);
      REQUIRE(do1.size() == batch.other.size());
      for (int s = 0; s < 6; ++s) {
        std::vector<double> l, dh, dother;
        a->forward(snn_net_test::single(batch, s), l);
        for (int k = 0; k < K; ++k) CHECK(l[uz(k)] == Approx(l1[uz(s * K + k)]).margin(1e-12));
        a->params().zero_grad();
        a->backward_inputs(std::vector<double>(w.begin() + s * K, w.begin() + (s + 1) * K), &dh, &dother);
        const std::size_t off = uz(batch.offsets[uz(s)]) * 7;
        REQUIRE(dother.size() == uz(batch.lengths[uz(s)]) * 7);
        for (std::size_t k = 0; k < dother.size(); ++k) CHECK(dother[k] == Approx(do1[off + k]).margin(1e-12));
        for (std::size_t k = 0; k < 4; ++k) CHECK(dh[k] == Approx(dh1[uz(s) * 4 + k]).margin(1e-12));
      }
    }
  }
}

TEST_CASE("snn: spiking ablations: every trainable tensor gets a finite, non-zero gradient", "[snn][ablation]") {
  const auto cfg = small_config();
  for (const char* enc : kSpiking) {
    SECTION(enc) {
      auto a = make_ablation(enc, cfg);
      SplitMix64 rng(23);
      init_gain(a->params(), rng, 2.0);
      const auto batch = snn_test::random_batch<double>(rng, 12, 6);
      std::vector<double> l;
      a->forward(batch, l);
      // Precondition: every head layer fires somewhere, otherwise the next layer's weights legitimately get 0.
      for (const auto& s : a->spike_counts()) {
        INFO(enc << " layer " << s.layer << " " << s.count << "/" << s.slots);
        REQUIRE(s.count > 0);
      }
      a->params().zero_grad();
      a->backward(snn_net_test::random_weights(rng, l.size()));
      for (const auto& p : a->params().all()) {
        double mag = 0;
        bool finite = true;
        for (double g : p.grad) {
          finite = finite && std::isfinite(g);
          mag += std::abs(g);
        }
        INFO(enc << " " << p.name);
        CHECK(finite);
        CHECK(mag > 0.0);
      }
      const auto spikes = a->spike_counts();
      CHECK(!spikes.empty());
      for (const auto& s : spikes) {
        INFO(s.layer);
        CHECK(s.count >= 0);
        CHECK(s.count <= s.slots);
      }
    }
  }
}

TEST_CASE("snn: spiking ablations: float and double agree", "[snn][ablation]") {
  const auto cfg = small_config();
  for (const char* enc : kSpiking) {
    SECTION(enc) {
      auto ad = make_ablation(enc, cfg);
      auto af = casrl::snn::make_actor<float>(enc, cfg);
      SplitMix64 rng(29);
      init_gain(ad->params(), rng, 1.5);
      af->params().copy_values_from(ad->params());
      const auto bd = snn_test::random_batch<double>(rng, 8, 5);
      const Batch<float> bf = snn_test::to_float(bd);
      std::vector<double> ld;
      std::vector<float> lf;
      ad->forward(bd, ld);
      af->forward(bf, lf);
      REQUIRE(ld.size() == lf.size());
      for (std::size_t i = 0; i < ld.size(); ++i) CHECK(static_cast<double>(lf[i]) == Approx(ld[i]).margin(2e-5));
      const auto wd = snn_net_test::random_weights(rng, ld.size());
      const std::vector<float> wf(wd.begin(), wd.end());
      ad->params().zero_grad();
      af->params().zero_grad();
      ad->backward(wd);
      af->backward(wf);
      for (std::size_t i = 0; i < ad->params().size(); ++i) {
        const auto& pd = ad->params()[i];
        const auto& pf = af->params()[i];
        for (std::size_t k = 0; k < pd.size(); ++k) {
          INFO(enc << " " << pd.name << "[" << k << "]");
          CHECK(static_cast<double>(pf.grad[k]) == Approx(pd.grad[k]).margin(1e-4).epsilon(1e-4));
        }
      }
    }
  }
}

TEST_CASE("snn: ATF-only backward on a hand-derived tiny case", "[snn][ablation]") {
  // E = A = O = F = K = 1, T = 2, one sample with n = 2. Weights chosen so that every membrane sits inside the
  // rectangular surrogate window (0, 1) and the spikes are: embedding agent 0 fires at both steps, agent 1 never;
  // fc1, host, fc2 fire at both steps.
  ActorConfig c;
  c.emb = c.atf = c.host_hidden = c.fc2 = c.n_actions = 1;
  c.T = 2;
  casrl::snn::AtfOnlyActor<double> a(c);
  auto& ps = a.params();
  const double we = 1.0, be = 0.0, w1 = 0.4, b1 = 0.1, wh = 1.0, bh = 0.0, wfh = 0.3, wfa = 0.45, bf = -0.1, wo = 2.0,
               bo = 0.5;
  ps.at("actor.enc.embed.weight").value = {we, 0, 0, 0, 0, 0, 0};
  ps.at("actor.enc.embed.bias").value = {be};
  ps.at("actor.fc1.weight").value = {w1};
  ps.at("actor.fc1.bias").value = {b1};
  ps.at("actor.host.weight").value = {wh, 0, 0, 0};
  ps.at("actor.host.bias").value = {bh};
  ps.at("actor.fc2.weight").value = {wfh, wfa};
  ps.at("actor.fc2.bias").value = {bf};
  ps.at("actor.out.weight").value = {wo};
  ps.at("actor.out.bias").value = {bo};
  Batch<double> b;
  const auto slot = b.add(2);
  const double host[4] = {0.8, 0.3, -0.2, 0.1};
  std::copy(host, host + 4, slot.host.begin());
  std::fill(slot.other.begin(), slot.other.end(), 0.0);
  slot.other[0] = 0.7;  // agent 0
  slot.other[7] = 0.3;  // agent 1
  std::vector<double> logits;
  a.forward(b, logits);

  // Forward by hand. Embedding currents 0.7 and 0.3; LIF v <- 0.5 v (1 - s) + c.
  const double c0 = we * 0.7 + be, c1 = we * 0.3 + be;
  const double e0v[2] = {c0, 0.5 * c0 * 0 + c0};    // agent 0 fires at t = 0 (0.7 > 0.5), so the reset zeroes it
  const double e1v[2] = {c1, 0.5 * c1 * 1 + c1};    // agent 1: 0.3, 0.45, never fires
  const double cur = w1 * 1 + 2 * b1;               // one spike per step, bias counted n = 2 times
  const double av[2] = {cur, cur};                  // 0.6 fires at both steps, reset in between
  const double ch = wh * 0.8 + bh;
  const double hv[2] = {ch, ch};                    // 0.8 fires at both steps
  const double fcur = wfh + wfa + bf;               // [host 1 ; fc1 1]
  const double fv[2] = {fcur, fcur};                // 0.65 fires at both steps
  REQUIRE(logits.size() == 1);
  CHECK(logits[0] == Approx(0.5 * (wo + bo) + (wo + bo)).epsilon(1e-14));

  ps.zero_grad();
  std::vector<double> dh, dob;
  a.backward_inputs({1.0}, &dh, &dob);

  // Backward by hand, dL/dlogit = 1. Output: logit = 0.5 I_0 + I_1, I_t = wo s_f,t + bo.
  const double gI[2] = {0.5, 1.0};
  CHECK(ps.at("actor.out.weight").grad[0] == Approx(gI[0] + gI[1]).epsilon(1e-14));
  CHECK(ps.at("actor.out.bias").grad[0] == Approx(gI[0] + gI[1]).epsilon(1e-14));
  // A LIF layer with dL/ds_t = gs_t (all spikes 1, all v in the window): at the last step dL/dc_1 = gs_1; one step
  // earlier s_0 also enters v_1 through the reset, dv_1/ds_0 = -0.5 v_0, and dv_1/dv_0 = 0.5 (1 - s_0) = 0.
  auto lif_back_fired = [](const double gs[2], const double v[2], double gc[2]) {
    gc[1] = gs[1];
    gc[0] = gs[0] + gc[1] * (-0.5 * v[0]);
  };
  const double gsf[2] = {wo * gI[0], wo * gI[1]};
  double gfc[2];
  lif_back_fired(gsf, fv, gfc);  // 0.35, 2
  CHECK(ps.at("actor.fc2.weight").grad[0] == Approx(gfc[0] + gfc[1]).epsilon(1e-14));  // host spikes are 1
  CHECK(ps.at("actor.fc2.weight").grad[1] == Approx(gfc[0] + gfc[1]).epsilon(1e-14));  // fc1 spikes are 1
  CHECK(ps.at("actor.fc2.bias").grad[0] == Approx(gfc[0] + gfc[1]).epsilon(1e-14));
  const double gsa[2] = {wfa * gfc[0], wfa * gfc[1]};
  double gcur[2];
  lif_back_fired(gsa, av, gcur);  // -0.1125, 0.9
  CHECK(ps.at("actor.fc1.weight").grad[0] == Approx(gcur[0] * 1 + gcur[1] * 1).epsilon(1e-13));  // summed spikes 1
  CHECK(ps.at("actor.fc1.bias").grad[0] == Approx(2 * (gcur[0] + gcur[1])).epsilon(1e-13));     // n = 2
  const double gsh[2] = {wfh * gfc[0], wfh * gfc[1]};
  double gch[2];
  lif_back_fired(gsh, hv, gch);
  const double gch_sum = gch[0] + gch[1];  // constant current: summed over steps
  CHECK(ps.at("actor.host.weight").grad[0] == Approx(gch_sum * 0.8).epsilon(1e-13));
  CHECK(ps.at("actor.host.weight").grad[1] == Approx(gch_sum * 0.3).epsilon(1e-13));
  CHECK(ps.at("actor.host.bias").grad[0] == Approx(gch_sum).epsilon(1e-13));
  CHECK(dh[0] == Approx(wh * gch_sum).epsilon(1e-13));
  CHECK(dh[1] == 0.0);
  // Embedding spikes receive w1 gcur_t each. Agent 0 fired at both steps (same rule as above).
  const double gse[2] = {w1 * gcur[0], w1 * gcur[1]};
  double ge0[2];
  lif_back_fired(gse, e0v, ge0);
  // Agent 1 never fired: the reset path dv_1/ds_0 = -0.5 v_0 still counts (the reset is differentiated), and the
  // leak dv_1/dv_0 = 0.5 (1 - s_0) = 0.5 carries the later gradient back.
  const double ge1_1 = gse[1];
  const double ge1_0 = gse[0] + ge1_1 * (-0.5 * e1v[0]) + ge1_1 * 0.5;
  const double gce0 = ge0[0] + ge0[1], gce1 = ge1_0 + ge1_1;
  CHECK(ps.at("actor.enc.embed.weight").grad[0] == Approx(gce0 * 0.7 + gce1 * 0.3).epsilon(1e-13));
  for (int k = 1; k < 7; ++k) CHECK(ps.at("actor.enc.embed.weight").grad[uz(k)] == 0.0);
  CHECK(ps.at("actor.enc.embed.bias").grad[0] == Approx(gce0 + gce1).epsilon(1e-13));
  CHECK(dob[0] == Approx(we * gce0).epsilon(1e-13));
  CHECK(dob[7] == Approx(we * gce1).epsilon(1e-13));
  CHECK(dob.size() == 14);  // the two agents' rows
  // The numbers the derivation gives (README §4 rules): spot values for the record.
  CHECK(gcur[0] == Approx(-0.1125));
  CHECK(gce1 == Approx(0.441));
}
