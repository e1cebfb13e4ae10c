#include "snn/fast_actor.h"

#include <algorithm>

#include "core/error.h"
#include "snn/ppo.h"
#include "snn/spike_product.h"

namespace casrl::snn {

namespace {

std::size_t sz(long long a) { return static_cast<std::size_t>(a); }

void load_layer(SpikeWeights& w, const ParamSet<float>& ps, const std::string& name, bool bias, int row0 = 0,
                int rows = -1) {
  const auto& t = ps.at(name + ".weight");
  w.assign(t.value.data(), t.shape[1], row0, rows < 0 ? t.shape[0] : rows,
           bias ? ps.at(name + ".bias").value.data() : nullptr);
}

struct Gate {
  SpikeWeights Wr, Ur, Wz, Uz, Wg, Ug;
  std::vector<float> bg;
  void load(const ParamSet<float>& ps, const std::string& name) {
    load_layer(Wr, ps, name + ".Wr", false);
    load_layer(Ur, ps, name + ".Ur", false);
    load_layer(Wz, ps, name + ".Wz", false);
    load_layer(Uz, ps, name + ".Uz", false);
    load_layer(Wg, ps, name + ".Wg", false);
    load_layer(Ug, ps, name + ".Ug", false);
    bg = ps.at(name + ".bg").value;
  }
};

// Reset neurons of one layer over T steps, layer-major: cur holds the input current of row t*P+p (t-major) and is
// overwritten with the membrane; s gets the spikes. v <- lam * v * (1 - s) + c (v = c at the first step).
template <bool kRect, bool kUnitLam>
void lif_impl(float lam, int T, int P, int n, float* cur, float* s) {
  for (int t = 0; t < T; ++t) {
    for (int p = 0; p < P; ++p) {
      float* c = cur + sz(t * P + p) * sz(n);
      float* so = s + sz(t * P + p) * sz(n);
      if (t == 0) {
        for (int k = 0; k < n; ++k) so[k] = kRect ? (c[k] > 0.5F ? 1.0F : 0.0F) : (c[k] >= 0.0F ? 1.0F : 0.0F);
        continue;
      }
      const float* v = cur + sz((t - 1) * P + p) * sz(n);
      const float* sp = s + sz((t - 1) * P + p) * sz(n);
      for (int k = 0; k < n; ++k) {
        const float vv = (kUnitLam ? v[k] * (1.0F - sp[k]) : lam * v[k] * (1.0F - sp[k])) + c[k];
        c[k] = vv;
        so[k] = kRect ? (vv > 0.5F ? 1.0F : 0.0F) : (vv >= 0.0F ? 1.0F : 0.0F);
      }
    }
  }
}

template <bool kRect>
void lif(float lam, int T, int P, int n, float* cur, float* s) {
  if (lam == 1.0F) {
    lif_impl<kRect, true>(lam, T, P, n, cur, s);
  } else {
    lif_impl<kRect, false>(lam, T, P, n, cur, s);
  }
}

// Copies rows [0, P) of a constant current to every step t (rows t*P+p).
void repeat_steps(int T, std::size_t block, std::vector<float>& v) {
  for (int t = 1; t < T; ++t) std::copy(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(block), v.begin() + static_cast<std::ptrdiff_t>(sz(t) * block));
}

}  // namespace

struct FastActor::Impl {
  SpikeWeights embed, vproj, proj, mlp1, mlp2, atf, host, fc2, out;
  Gate g1, g2;
  bool loaded = false;
  // Scratch, grown on demand (no allocation once warm). Position rows t*P+p, agent rows t*B+b.
  std::vector<float> e_c, e_s, v_c, v_s, z, a1_c, a1_s, m1_c, m1_s, m2_c, m2_s;
  std::vector<float> g_z, g_r, g_rx, g_h;
  std::vector<float> sum_o2, atf_c, atf_s, h_c, h_s, fin, f_c, f_s, o_c, o_v, logits_buf;
  std::vector<int> z_rows;

  SpikeInput in_x, in_y, in_rx;  // a layer's gathered input (reused by every product that reads it)
  long long dense_calls = 0, sparse_calls = 0;

  void gather(SpikeInput& in, const std::vector<float>& x, int width, int rows, ProductKernel k, bool binary = true) {
    in.gather(x.data(), width, width, nullptr, rows, binary, k);
    ++(in.dense() ? dense_calls : sparse_calls);
  }
  void product(const SpikeWeights& w, const SpikeInput& in, ProductInit init, std::vector<float>& y) {
    spike_product(w, in, init, y.data(), w.out());
  }

  // Spiking gate on R rows: x, y binary [R, E], gathered in xi, yi; x is replaced by o = (1 - z) x + z h. Rows
  // where no z gate fires are o = x exactly, so r and h are computed only for the rows where one does.
  void gate(const Gate& g, int R, int E, std::vector<float>& x, const SpikeInput& xi, const SpikeInput& yi,
            ProductKernel k) {
    spike_product(g.Wz, yi, ProductInit::kZero, g_z.data(), E, &g.Uz, &xi);
    z_rows.clear();
    for (int r = 0; r < R; ++r) {
      float* zr = g_z.data() + sz(r) * sz(E);
      bool any = false;
      for (int c = 0; c < E; ++c) {
        zr[c] -= g.bg[sz(c)];
        any = any || zr[c] >= 0.0F;
      }
      if (any) z_rows.push_back(r);
    }
    if (z_rows.empty()) return;
    const int n = static_cast<int>(z_rows.size());
    spike_product(g.Wr, yi, ProductInit::kZero, g_r.data(), E, &g.Ur, &xi, z_rows.data(), n);
    std::fill(g_rx.begin(), g_rx.begin() + static_cast<std::ptrdiff_t>(sz(R) * sz(E)), 0.0F);
    for (int r : z_rows) {
      const std::size_t o0 = sz(r) * sz(E);
      for (int c = 0; c < E; ++c) g_rx[o0 + sz(c)] = x[o0 + sz(c)] != 0.0F && g_r[o0 + sz(c)] >= 0.0F ? 1.0F : 0.0F;
    }
    gather(in_rx, g_rx, E, R, k);
    spike_product(g.Wg, yi, ProductInit::kZero, g_h.data(), E, &g.Ug, &in_rx, z_rows.data(), n);
    for (int r : z_rows) {
      const std::size_t o0 = sz(r) * sz(E);
      for (int c = 0; c < E; ++c) {
        const float zz = g_z[o0 + sz(c)] >= 0.0F ? 1.0F : 0.0F;
        const float h = g_h[o0 + sz(c)] >= 0.0F ? 1.0F : 0.0F;
        x[o0 + sz(c)] = (1.0F - zz) * x[o0 + sz(c)] + zz * h;
      }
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
  load_layer(m.embed, ps, "actor.enc.embed", true);
  if (m.embed.out() != cfg_.emb) throw InputError("FastActor::load: actor.enc.embed does not match the config width");
  load_layer(m.vproj, ps, "actor.enc.kv", true, I, I);  // V = rows I..2I-1 of K|V
  load_layer(m.proj, ps, "actor.enc.proj", true);
  m.g1.load(ps, "actor.enc.gate1");
  load_layer(m.mlp1, ps, "actor.enc.mlp1", true);
  load_layer(m.mlp2, ps, "actor.enc.mlp2", true);
  m.g2.load(ps, "actor.enc.gate2");
  load_layer(m.atf, ps, "actor.atf", true);
  load_layer(m.host, ps, "actor.host", true);
  load_layer(m.fc2, ps, "actor.fc2", true);
  load_layer(m.out, ps, "actor.out", true);
  m.loaded = true;
}

std::pair<long long, long long> FastActor::kernel_calls() const { return {impl_->dense_calls, impl_->sparse_calls}; }

void FastActor::logits(const Batch<float>& batch, std::vector<float>& out) {
  Impl& m = *impl_;
  if (!m.loaded) throw Error("FastActor::logits called before load()");
  batch.check("actor input");
  const ProductKernel k = mode_ == Mode::kDense    ? ProductKernel::kDense
                          : mode_ == Mode::kSparse ? ProductKernel::kSparse
                                                   : ProductKernel::kAuto;
  const int P = batch.positions(), B = batch.B;
  const int T = cfg_.T, E = cfg_.emb, I = cfg_.inner(), M = cfg_.mlp_hidden;
  const int A = cfg_.atf, O = cfg_.host_hidden, F = cfg_.fc2, K = cfg_.n_actions;
  const int R = T * P, RB = T * B;
  for (auto* v : {&m.e_c, &m.e_s, &m.z, &m.a1_c, &m.a1_s, &m.m2_c, &m.m2_s, &m.g_z, &m.g_r, &m.g_rx, &m.g_h})
    v->resize(sz(R) * sz(E));
  for (auto* v : {&m.v_c, &m.v_s}) v->resize(sz(R) * sz(I));
  for (auto* v : {&m.m1_c, &m.m1_s}) v->resize(sz(R) * sz(M));
  m.sum_o2.resize(sz(RB) * sz(E));
  for (auto* v : {&m.atf_c, &m.atf_s}) v->resize(sz(RB) * sz(A));
  m.h_c.resize(sz(RB) * sz(O));
  m.fin.resize(sz(RB) * sz(O + A));
  for (auto* v : {&m.f_c, &m.f_s}) v->resize(sz(RB) * sz(F));
  m.o_c.resize(sz(RB) * sz(K));
  m.o_v.resize(sz(B) * sz(K));
  const std::vector<int>& off = batch.offsets;

  // Encoder: every position of every agent, all T steps of a layer at once.
  if (P > 0) {
    m.gather(m.in_x, batch.other, kOtherDim, P, ProductKernel::kDense, false);
    m.product(m.embed, m.in_x, ProductInit::kBias, m.e_c);
    repeat_steps(T, sz(P) * sz(E), m.e_c);  // a constant current
    lif<true>(1.0F, T, P, E, m.e_c.data(), m.e_s.data());
    SpikeInput& in_e = m.in_x;  // emb spikes: the V projection's and gate 1's x input
    m.gather(in_e, m.e_s, E, R, k);
    m.product(m.vproj, in_e, ProductInit::kBias, m.v_c);
    lif<false>(1.0F, T, P, I, m.v_c.data(), m.v_s.data());
    // Attention = causal mask: u_i = mean_{j<=i} V_j, so proj(u_i) = (sum_{j<=i} V_j W) / (i+1) + b.
    m.gather(m.in_y, m.v_s, I, R, k);
    m.product(m.proj, m.in_y, ProductInit::kZero, m.z);
    const float* pb = m.proj.bias();
    for (int t = 0; t < T; ++t) {
      for (int b = 0; b < B; ++b) {
        const int n = batch.lengths[sz(b)];
        for (int i = 0; i < n; ++i) {
          const std::size_t r = sz(t * P + off[sz(b)] + i) * sz(E);
          float* zi = m.z.data() + r;
          if (i > 0) {
            const float* zp = zi - E;  // the running sum of the previous position
            for (int c = 0; c < E; ++c) zi[c] += zp[c];
          }
          const float inv = 1.0F / static_cast<float>(i + 1);
          float* ci = m.a1_c.data() + r;
          for (int c = 0; c < E; ++c) ci[c] = zi[c] * inv + pb[c];
        }
      }
    }
    lif<true>(1.0F, T, P, E, m.a1_c.data(), m.a1_s.data());
    m.gather(m.in_y, m.a1_s, E, R, k);
    std::vector<float>& o1 = m.e_s;  // gate 1 output, in place of its x input
    m.gate(m.g1, R, E, o1, in_e, m.in_y, k);
    m.gather(m.in_x, o1, E, R, k);  // o1: mlp1's and gate 2's x input
    m.product(m.mlp1, m.in_x, ProductInit::kBias, m.m1_c);
    lif<true>(1.0F, T, P, M, m.m1_c.data(), m.m1_s.data());
    m.gather(m.in_y, m.m1_s, M, R, k);
    m.product(m.mlp2, m.in_y, ProductInit::kBias, m.m2_c);
    lif<true>(1.0F, T, P, E, m.m2_c.data(), m.m2_s.data());
    m.gather(m.in_y, m.m2_s, E, R, k);
    m.gate(m.g2, R, E, o1, m.in_x, m.in_y, k);  // o2, in place of o1
  }

  // ATF: current = W sum_i o2_i + n b (the bias counted n times), per agent and step.
  std::fill(m.sum_o2.begin(), m.sum_o2.end(), 0.0F);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < B; ++b) {
      float* s = m.sum_o2.data() + sz(t * B + b) * sz(E);
      for (int i = 0; i < batch.lengths[sz(b)]; ++i) {
        const float* o = m.e_s.data() + sz(t * P + off[sz(b)] + i) * sz(E);
        for (int c = 0; c < E; ++c) s[c] += o[c];
      }
    }
  }
  m.gather(m.in_x, m.sum_o2, E, RB, k, false);
  m.product(m.atf, m.in_x, ProductInit::kZero, m.atf_c);
  for (int t = 0; t < T; ++t) {
    for (int b = 0; b < B; ++b) {
      const float n = static_cast<float>(batch.lengths[sz(b)]);
      float* c = m.atf_c.data() + sz(t * B + b) * sz(A);
      for (int j = 0; j < A; ++j) c[j] += n * m.atf.bias()[j];
    }
  }
  lif<true>(0.5F, T, B, A, m.atf_c.data(), m.atf_s.data());
  // Host branch (a constant current), then fc2 on [host spikes | ATF spikes] and the leaky output.
  m.gather(m.in_x, batch.host, kHostDim, B, ProductKernel::kDense, false);
  m.product(m.host, m.in_x, ProductInit::kBias, m.h_c);
  repeat_steps(T, sz(B) * sz(O), m.h_c);
  std::vector<float>& h_s = m.h_s;
  h_s.resize(sz(RB) * sz(O));
  lif<true>(0.5F, T, B, O, m.h_c.data(), h_s.data());
  for (int r = 0; r < RB; ++r) {
    std::copy(h_s.begin() + static_cast<std::ptrdiff_t>(sz(r) * sz(O)), h_s.begin() + static_cast<std::ptrdiff_t>(sz(r + 1) * sz(O)),
              m.fin.begin() + static_cast<std::ptrdiff_t>(sz(r) * sz(O + A)));
    std::copy(m.atf_s.begin() + static_cast<std::ptrdiff_t>(sz(r) * sz(A)), m.atf_s.begin() + static_cast<std::ptrdiff_t>(sz(r + 1) * sz(A)),
              m.fin.begin() + static_cast<std::ptrdiff_t>(sz(r) * sz(O + A) + sz(O)));
  }
  m.gather(m.in_x, m.fin, O + A, RB, k);
  m.product(m.fc2, m.in_x, ProductInit::kBias, m.f_c);
  lif<true>(0.5F, T, B, F, m.f_c.data(), m.f_s.data());
  m.gather(m.in_x, m.f_s, F, RB, k);
  m.product(m.out, m.in_x, ProductInit::kBias, m.o_c);
  for (int b = 0; b < B; ++b) {
    float* ov = m.o_v.data() + sz(b) * sz(K);
    for (int t = 0; t < T; ++t) {
      const float* c = m.o_c.data() + sz(t * B + b) * sz(K);
      for (int j = 0; j < K; ++j) ov[j] = t == 0 ? c[j] : c[j] + 0.5F * ov[j];
    }
  }
  out.assign(m.o_v.begin(), m.o_v.begin() + static_cast<std::ptrdiff_t>(sz(B) * sz(K)));
}

void FastActor::probs(const Batch<float>& batch, std::vector<float>& out) {
  logits(batch, impl_->logits_buf);
  out = softmax(impl_->logits_buf, cfg_.n_actions);
}

}  // namespace casrl::snn
