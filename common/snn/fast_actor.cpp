#include "snn/fast_actor.h"

#include <Eigen/Dense>
#include <cmath>

#include "core/error.h"
#include "snn/actor.h"
#include "snn/ppo.h"

namespace casrl::snn {

namespace {

using VecF = Eigen::VectorXf;
using MapV = Eigen::Map<VecF>;
using CMapV = Eigen::Map<const VecF>;

// W^T of a Linear layer: row k holds the weights of input k to every output (contiguous).
struct TLayer {
  int in = 0, out = 0;
  std::vector<float> wt;  // [in][out]
  std::vector<float> b;   // [out] (empty: no bias)

  void load(const ParamSet<float>& ps, const std::string& name, bool bias, int row0 = 0, int rows = -1) {
    const auto& w = ps.at(name + ".weight");
    const int full_out = w.shape[0];
    in = w.shape[1];
    out = rows < 0 ? full_out : rows;
    wt.assign(static_cast<std::size_t>(in) * static_cast<std::size_t>(out), 0.0F);
    for (int o = 0; o < out; ++o) {
      for (int k = 0; k < in; ++k) {
        wt[static_cast<std::size_t>(k) * static_cast<std::size_t>(out) + static_cast<std::size_t>(o)] =
            w.value[static_cast<std::size_t>(row0 + o) * static_cast<std::size_t>(in) + static_cast<std::size_t>(k)];
      }
    }
    b.clear();
    if (bias) {
      const auto& bb = ps.at(name + ".bias");
      b.assign(bb.value.begin() + row0, bb.value.begin() + row0 + out);
    }
  }
  CMapV row(int k) const { return CMapV(wt.data() + static_cast<std::size_t>(k) * static_cast<std::size_t>(out), out); }

  // o += sum of the rows in idx (binary inputs).
  void add_rows(const std::vector<int>& idx, float* o) const {
    MapV y(o, out);
    std::size_t j = 0;
    const std::size_t n = idx.size();
    for (; j + 4 <= n; j += 4) y += (row(idx[j]) + row(idx[j + 1])) + (row(idx[j + 2]) + row(idx[j + 3]));
    for (; j < n; ++j) y += row(idx[j]);
  }
  // o += sum_k x[k] * row(k) over the nonzero x[k].
  void add_weighted(const float* x, float* o) const {
    MapV y(o, out);
    for (int k = 0; k < in; ++k) {
      if (x[k] != 0.0F) y += x[k] * row(k);
    }
  }
  // o = b (or 0).
  void init(float* o) const {
    if (b.empty()) {
      MapV(o, out).setZero();
    } else {
      MapV(o, out) = CMapV(b.data(), out);
    }
  }
};

struct TGate {
  TLayer Wr, Ur, Wz, Uz, Wg, Ug;
  std::vector<float> bg;
  void load(const ParamSet<float>& ps, const std::string& name) {
    Wr.load(ps, name + ".Wr", false);
    Ur.load(ps, name + ".Ur", false);
    Wz.load(ps, name + ".Wz", false);
    Uz.load(ps, name + ".Uz", false);
    Wg.load(ps, name + ".Wg", false);
    Ug.load(ps, name + ".Ug", false);
    bg = ps.at(name + ".bg").value;
  }
};

void active(const float* s, int n, std::vector<int>& idx) {
  idx.clear();
  for (int k = 0; k < n; ++k) {
    if (s[k] != 0.0F) idx.push_back(k);
  }
}

// Reset neuron step: v <- lam * v * (1 - s) + c (v = c at the first step); s = fire(v).
template <bool kRect>
void step(float lam, bool first, const float* c, float* v, float* s, int n) {
  for (int k = 0; k < n; ++k) {
    const float vv = first ? c[k] : (lam == 1.0F ? v[k] * (1.0F - s[k]) : lam * v[k] * (1.0F - s[k])) + c[k];
    v[k] = vv;
    s[k] = kRect ? (vv > 0.5F ? 1.0F : 0.0F) : (vv >= 0.0F ? 1.0F : 0.0F);
  }
}

}  // namespace

struct FastActor::Impl {
  TLayer embed, vproj, proj, mlp1, mlp2, atf, host, fc2, out;
  TGate g1, g2;
  bool loaded = false;
  std::unique_ptr<Actor<float>> dense;  // the training forward, for Mode::kDense

  // Scratch, grown on demand (no per-call allocation once warm).
  std::vector<float> ce, e_v, e_s, v_v, v_s, u, a1_v, a1_s, o1, m1_v, m1_s, m2_v, m2_s, o2;
  std::vector<float> cnt, cur, gtmp, r_pre, z_pre, h_pre, rx, sum_o2;
  std::vector<float> ch, atf_v, atf_s, h_v, h_s, f_v, f_s, out_v, fin;
  std::vector<std::vector<int>> idx_e;
  std::vector<int> ia, ib, ic, off;
  std::vector<float> logits_buf;

  // Spiking gate for one position: x, y binary [E]; writes o [E].
  void gate(const TGate& g, int E, const float* x, const std::vector<int>& xi, const std::vector<int>& yi, float* o) {
    r_pre.resize(static_cast<std::size_t>(E));
    z_pre.resize(static_cast<std::size_t>(E));
    h_pre.resize(static_cast<std::size_t>(E));
    std::fill(r_pre.begin(), r_pre.end(), 0.0F);
    g.Wr.add_rows(yi, r_pre.data());
    std::vector<float>& tmp = gtmp;
    tmp.assign(static_cast<std::size_t>(E), 0.0F);
    g.Ur.add_rows(xi, tmp.data());
    MapV(r_pre.data(), E) += CMapV(tmp.data(), E);
    std::fill(z_pre.begin(), z_pre.end(), 0.0F);
    g.Wz.add_rows(yi, z_pre.data());
    std::fill(tmp.begin(), tmp.end(), 0.0F);
    g.Uz.add_rows(xi, tmp.data());
    MapV(z_pre.data(), E) += CMapV(tmp.data(), E);
    MapV(z_pre.data(), E) -= CMapV(g.bg.data(), E);
    ic.clear();  // active inputs of r * x
    for (int k : xi) {
      if (r_pre[static_cast<std::size_t>(k)] >= 0.0F) ic.push_back(k);
    }
    std::fill(h_pre.begin(), h_pre.end(), 0.0F);
    g.Wg.add_rows(yi, h_pre.data());
    std::fill(tmp.begin(), tmp.end(), 0.0F);
    g.Ug.add_rows(ic, tmp.data());
    MapV(h_pre.data(), E) += CMapV(tmp.data(), E);
    for (int k = 0; k < E; ++k) {
      const float z = z_pre[static_cast<std::size_t>(k)] >= 0.0F ? 1.0F : 0.0F;
      const float h = h_pre[static_cast<std::size_t>(k)] >= 0.0F ? 1.0F : 0.0F;
      o[k] = (1.0F - z) * x[k] + z * h;
    }
  }
};

FastActor::FastActor(const ActorConfig& cfg, Mode mode) : cfg_(cfg), mode_(mode), impl_(std::make_unique<Impl>()) {
  validate(cfg_);
}
FastActor::~FastActor() = default;
FastActor::FastActor(FastActor&&) noexcept = default;
FastActor& FastActor::operator=(FastActor&&) noexcept = default;

void FastActor::load(const ParamSet<float>& ps) {
  Impl& m = *impl_;
  const int I = cfg_.inner();
  m.embed.load(ps, "actor.enc.embed", true);
  if (m.embed.out != cfg_.emb) throw InputError("FastActor::load: actor.enc.embed does not match the config width");
  m.vproj.load(ps, "actor.enc.kv", true, I, I);  // V = rows I..2I-1 of K|V
  m.proj.load(ps, "actor.enc.proj", true);
  m.g1.load(ps, "actor.enc.gate1");
  m.mlp1.load(ps, "actor.enc.mlp1", true);
  m.mlp2.load(ps, "actor.enc.mlp2", true);
  m.g2.load(ps, "actor.enc.gate2");
  m.atf.load(ps, "actor.atf", true);
  m.host.load(ps, "actor.host", true);
  m.fc2.load(ps, "actor.fc2", true);
  m.out.load(ps, "actor.out", true);
  if (mode_ != Mode::kSparse) {
    if (!m.dense) m.dense = std::make_unique<Actor<float>>(cfg_);
    m.dense->params().copy_values_from(ps);
  }
  m.loaded = true;
}

void FastActor::logits(const Batch<float>& batch, std::vector<float>& out) {
  Impl& m = *impl_;
  if (!m.loaded) throw Error("FastActor::logits called before load()");
  batch.check("actor input");
  const int P = batch.positions();
  if (mode_ == Mode::kDense || (mode_ == Mode::kAuto && P >= 32 && cfg_.emb <= 128)) {
    m.dense->forward(batch, out);
    return;
  }
  const int T = cfg_.T, E = cfg_.emb, I = cfg_.inner(), M = cfg_.mlp_hidden;
  const int A = cfg_.atf, O = cfg_.host_hidden, F = cfg_.fc2, K = cfg_.n_actions, B = batch.B;
  const auto sz = [](int a, int b) { return static_cast<std::size_t>(a) * static_cast<std::size_t>(b); };
  for (auto* v : {&m.ce, &m.e_v, &m.e_s, &m.a1_v, &m.a1_s, &m.o1, &m.m2_v, &m.m2_s, &m.o2}) v->resize(sz(P, E));
  for (auto* v : {&m.v_v, &m.v_s, &m.u}) v->resize(sz(P, I));
  for (auto* v : {&m.m1_v, &m.m1_s}) v->resize(sz(P, M));
  for (auto* v : {&m.atf_v, &m.atf_s}) v->resize(sz(B, A));
  for (auto* v : {&m.ch, &m.h_v, &m.h_s}) v->resize(sz(B, O));
  for (auto* v : {&m.f_v, &m.f_s}) v->resize(sz(B, F));
  m.out_v.resize(sz(B, K));
  m.cnt.resize(static_cast<std::size_t>(I));
  m.sum_o2.resize(static_cast<std::size_t>(E));
  m.fin.resize(static_cast<std::size_t>(O + A));
  if (m.idx_e.size() < static_cast<std::size_t>(P)) m.idx_e.resize(static_cast<std::size_t>(P));
  std::vector<int>& off = m.off;
  off.assign(static_cast<std::size_t>(B) + 1, 0);
  for (int b = 0; b < B; ++b)
    off[static_cast<std::size_t>(b) + 1] =
        off[static_cast<std::size_t>(b)] + batch.lengths[static_cast<std::size_t>(b)];

  // Constant currents.
  for (int b = 0; b < B; ++b) {
    for (int i = 0; i < batch.lengths[static_cast<std::size_t>(b)]; ++i) {
      float* c = m.ce.data() + sz(off[static_cast<std::size_t>(b)] + i, E);
      m.embed.init(c);
      m.embed.add_weighted(batch.other.data() + (sz(b, batch.N_max) + static_cast<std::size_t>(i)) * kOtherDim, c);
    }
    float* c = m.ch.data() + sz(b, O);
    m.host.init(c);
    m.host.add_weighted(batch.host.data() + sz(b, kHostDim), c);
  }

  m.cur.resize(static_cast<std::size_t>(std::max({E, I, M, A, F, K})));
  for (int t = 0; t < T; ++t) {
    const bool first = t == 0;
    for (int p = 0; p < P; ++p) {
      float* es = m.e_s.data() + sz(p, E);
      step<true>(1.0F, first, m.ce.data() + sz(p, E), m.e_v.data() + sz(p, E), es, E);
      active(es, E, m.idx_e[static_cast<std::size_t>(p)]);
      m.vproj.init(m.cur.data());
      m.vproj.add_rows(m.idx_e[static_cast<std::size_t>(p)], m.cur.data());
      step<false>(1.0F, first, m.cur.data(), m.v_v.data() + sz(p, I), m.v_s.data() + sz(p, I), I);
    }
    for (int b = 0; b < B; ++b) {
      const int n = batch.lengths[static_cast<std::size_t>(b)], o = off[static_cast<std::size_t>(b)];
      std::fill(m.cnt.begin(), m.cnt.end(), 0.0F);
      for (int i = 0; i < n; ++i) {
        MapV(m.cnt.data(), I) += CMapV(m.v_s.data() + sz(o + i, I), I);  // integer counts: exact
        MapV(m.u.data() + sz(o + i, I), I) = CMapV(m.cnt.data(), I) * (1.0F / static_cast<float>(i + 1));
      }
    }
    for (int p = 0; p < P; ++p) {
      float* a1s = m.a1_s.data() + sz(p, E);
      m.proj.init(m.cur.data());
      m.proj.add_weighted(m.u.data() + sz(p, I), m.cur.data());
      step<true>(1.0F, first, m.cur.data(), m.a1_v.data() + sz(p, E), a1s, E);
      active(a1s, E, m.ia);
      float* o1 = m.o1.data() + sz(p, E);
      m.gate(m.g1, E, m.e_s.data() + sz(p, E), m.idx_e[static_cast<std::size_t>(p)], m.ia, o1);
      active(o1, E, m.ib);
      m.mlp1.init(m.cur.data());
      m.mlp1.add_rows(m.ib, m.cur.data());
      float* m1s = m.m1_s.data() + sz(p, M);
      step<true>(1.0F, first, m.cur.data(), m.m1_v.data() + sz(p, M), m1s, M);
      active(m1s, M, m.ia);
      m.mlp2.init(m.cur.data());
      m.mlp2.add_rows(m.ia, m.cur.data());
      float* m2s = m.m2_s.data() + sz(p, E);
      step<true>(1.0F, first, m.cur.data(), m.m2_v.data() + sz(p, E), m2s, E);
      active(m2s, E, m.ia);
      m.gate(m.g2, E, o1, m.ib, m.ia, m.o2.data() + sz(p, E));
    }
    for (int b = 0; b < B; ++b) {
      const int n = batch.lengths[static_cast<std::size_t>(b)], o = off[static_cast<std::size_t>(b)];
      std::fill(m.sum_o2.begin(), m.sum_o2.end(), 0.0F);
      for (int i = 0; i < n; ++i) MapV(m.sum_o2.data(), E) += CMapV(m.o2.data() + sz(o + i, E), E);
      // ATF current = W sum + n b (the bias counted n times).
      std::fill(m.cur.begin(), m.cur.begin() + A, 0.0F);
      m.atf.add_weighted(m.sum_o2.data(), m.cur.data());
      MapV(m.cur.data(), A) += static_cast<float>(n) * CMapV(m.atf.b.data(), A);
      float* as = m.atf_s.data() + sz(b, A);
      step<true>(0.5F, first, m.cur.data(), m.atf_v.data() + sz(b, A), as, A);
      float* hs = m.h_s.data() + sz(b, O);
      step<true>(0.5F, first, m.ch.data() + sz(b, O), m.h_v.data() + sz(b, O), hs, O);
      std::copy(hs, hs + O, m.fin.begin());
      std::copy(as, as + A, m.fin.begin() + O);
      active(m.fin.data(), O + A, m.ia);
      m.fc2.init(m.cur.data());
      m.fc2.add_rows(m.ia, m.cur.data());
      float* fs = m.f_s.data() + sz(b, F);
      step<true>(0.5F, first, m.cur.data(), m.f_v.data() + sz(b, F), fs, F);
      active(fs, F, m.ia);
      m.out.init(m.cur.data());
      m.out.add_rows(m.ia, m.cur.data());
      float* ov = m.out_v.data() + sz(b, K);
      for (int k = 0; k < K; ++k)
        ov[k] = first ? m.cur[static_cast<std::size_t>(k)] : m.cur[static_cast<std::size_t>(k)] + 0.5F * ov[k];
    }
  }
  out.assign(m.out_v.begin(), m.out_v.begin() + static_cast<std::ptrdiff_t>(sz(B, K)));
}

void FastActor::probs(const Batch<float>& batch, std::vector<float>& out) {
  logits(batch, impl_->logits_buf);
  out = softmax(impl_->logits_buf, cfg_.n_actions);
}

}  // namespace casrl::snn
