#pragma once
// Gating unit (Eq. 10), spiking or smooth.
#include "snn/blocks/neuron.h"
#include "snn/blocks/spike_linear.h"

namespace casrl::snn::blocks {

// ---------------------------------------------------------------------------------------------------------------
// Gating unit (Eq. 10): r = a(Wr y + Ur x), z = a(Wz y + Uz x - bg), h = a_h(Wg y + Ug (r x)), o = (1 - z) x + z h.
// Spiking: a = a_h = Heaviside with the erf surrogate (README §3 G). Smooth: a = sigmoid, a_h = tanh (README §5).

struct GateIdx {
  int bg = -1;
  Lin Wr, Ur, Wz, Uz, Wg, Ug;
};

template <class S>
GateIdx add_gate(ParamSet<S>& ps, const std::string& name, int E, double gate_bias) {
  GateIdx g;
  g.bg = ps.add(name + ".bg", {E}, gate_bias, gate_bias);
  g.Wr = add_linear(ps, name + ".Wr", E, E, false);
  g.Ur = add_linear(ps, name + ".Ur", E, E, false);
  g.Wz = add_linear(ps, name + ".Wz", E, E, false);
  g.Uz = add_linear(ps, name + ".Uz", E, E, false);
  g.Wg = add_linear(ps, name + ".Wg", E, E, false);
  g.Ug = add_linear(ps, name + ".Ug", E, E, false);
  return g;
}

template <class S>
struct Gate {
  GateIdx idx;
  bool spiking = true;
  Mat<S> rp, zp, hp, r, z, h, rx, o;
  Mat<S> gz, ghp, grx, grp, sz, sh, sr;  // backward scratch (sz, sh, sr: spiking surrogates of zp, hp, rp)
  SpikeOperand<S> opx, opy, oprx;         // x, y and r x; binary in a spiking gate
  SpikeLinearScratch sl;

  // d a / d pre given pre and a (compile-time choice: the loops vectorise).
  template <bool kSpiking>
  static S dact(S pre, S a) {
    if constexpr (kSpiking) return detail::surrogate(Spike::G, pre);
    return a * (S(1) - a);
  }
  template <bool kSpiking>
  static S dact_h(S pre, S a) {
    if constexpr (kSpiking) return detail::surrogate(Spike::G, pre);
    return S(1) - a * a;
  }

  void add_params(ParamSet<S>& ps, const std::string& name, int E, double gate_bias, bool spiking_gate) {
    idx = add_gate(ps, name, E, gate_bias);
    spiking = spiking_gate;
  }

  void forward(const ParamSet<S>& ps, const Mat<S>& x, const Mat<S>& y) {
    using detail::W;
    const Idx E = x.rows(), n = x.cols();
    opx.set(x, spiking);
    opy.set(y, spiking);
    spike_linear(ps, idx.Wr, opy, rp, false, sl);
    spike_linear(ps, idx.Ur, opx, rp, true, sl);
    spike_linear(ps, idx.Wz, opy, zp, false, sl);
    spike_linear(ps, idx.Uz, opx, zp, true, sl);
    zp.colwise() -= detail::bvec(ps, idx.bg, static_cast<int>(E));
    r.resize(E, n);
    z.resize(E, n);
    rx.resize(E, n);
    h.resize(E, n);
    o.resize(E, n);
    // The activation is chosen at compile time and applied to whole arrays (Eigen's vectorised exp and tanh: a
    // scalar std::exp / std::tanh per element was most of the smooth gate's time).
    if (spiking) {
      const auto fire = [](const auto& v) { return (v >= S(0)).template cast<S>(); };  // detail::fire(Spike::G, .)
      gate_values(x, ps, fire, fire);
    } else {
      gate_values(
          x, ps, [](const auto& v) { return (S(1) + (-v).exp()).inverse(); }, [](const auto& v) { return v.tanh(); });
    }
  }

  template <class A, class AH>
  void gate_values(const Mat<S>& x, const ParamSet<S>& ps, A a, AH a_h) {
    r.array() = a(rp.array());
    z.array() = a(zp.array());
    rx.array() = r.array() * x.array();
    oprx.set(rx, spiking);
    spike_linear(ps, idx.Wg, opy, hp, false, sl);
    spike_linear(ps, idx.Ug, oprx, hp, true, sl);
    h.array() = a_h(hp.array());
    o.array() = (S(1) - z.array()) * x.array() + z.array() * h.array();
  }

  // gx, gy are overwritten with dL/dx, dL/dy.
  void backward(ParamSet<S>& ps, const Mat<S>& x, const Mat<S>& y, const Mat<S>& go, Mat<S>& gx, Mat<S>& gy) {
    if (spiking) {
      backward_impl<true>(ps, x, y, go, gx, gy);
    } else {
      backward_impl<false>(ps, x, y, go, gx, gy);
    }
  }

  // y is read through opy (set by forward).
  template <bool kSp>
  void backward_impl(ParamSet<S>& ps, const Mat<S>& x, const Mat<S>& /*y*/, const Mat<S>& go, Mat<S>& gx, Mat<S>& gy) {
    using detail::W;
    const Idx E = x.rows(), n = x.cols();
    gz.resize(E, n);
    ghp.resize(E, n);
    gx.resize(E, n);
    const std::size_t N = static_cast<std::size_t>(E) * static_cast<std::size_t>(n);
    if constexpr (kSp) {  // vectorised exp, outside the loops (a scalar exp per element dominated them)
      sz.resize(E, n);
      sh.resize(E, n);
      detail::surrogates(Spike::G, zp.data(), sz.data(), N);
      detail::surrogates(Spike::G, hp.data(), sh.data(), N);
      for (Idx k = 0; k < E * n; ++k) {
        const S g = go(k);
        gz(k) = g * (h(k) - x(k)) * sz(k);
        ghp(k) = g * z(k) * sh(k);
        gx(k) = g * (S(1) - z(k));
      }
    } else {
      for (Idx k = 0; k < E * n; ++k) {
        const S g = go(k);
        gz(k) = g * (h(k) - x(k)) * dact<kSp>(zp(k), z(k));
        ghp(k) = g * z(k) * dact_h<kSp>(hp(k), h(k));
        gx(k) = g * (S(1) - z(k));
      }
    }
    // While no z gate fires (the usual state of a spiking gate at b_g = 2), the h and r paths carry no gradient:
    // skip their GEMMs (they would add exact zeros).
    const bool h_path = !ghp.isZero(S(0));
    if (h_path) {
      spike_linear_grad(ps, idx.Wg, opy, ghp, sl);
      spike_linear_grad(ps, idx.Ug, oprx, ghp, sl);
      gy.noalias() = W(ps, idx.Wg).transpose() * ghp;
      grx.noalias() = W(ps, idx.Ug).transpose() * ghp;
      grp.resize(E, n);
      if constexpr (kSp) {
        sr.resize(E, n);
        detail::surrogates(Spike::G, rp.data(), sr.data(), N);
        for (Idx k = 0; k < E * n; ++k) {
          grp(k) = grx(k) * x(k) * sr(k);
          gx(k) += grx(k) * r(k);
        }
      } else {
        for (Idx k = 0; k < E * n; ++k) {
          grp(k) = grx(k) * x(k) * dact<kSp>(rp(k), r(k));
          gx(k) += grx(k) * r(k);
        }
      }
    }
    spike_linear_grad(ps, idx.Wz, opy, gz, sl);
    spike_linear_grad(ps, idx.Uz, opx, gz, sl);
    detail::gvec(ps, idx.bg, static_cast<int>(E)).noalias() -= detail::row_sums(gz);
    if (h_path) {
      gy.noalias() += W(ps, idx.Wz).transpose() * gz;
    } else {
      gy.noalias() = W(ps, idx.Wz).transpose() * gz;
    }
    gx.noalias() += W(ps, idx.Uz).transpose() * gz;
    if (h_path) {
      spike_linear_grad(ps, idx.Wr, opy, grp, sl);
      spike_linear_grad(ps, idx.Ur, opx, grp, sl);
      gy.noalias() += W(ps, idx.Wr).transpose() * grp;
      gx.noalias() += W(ps, idx.Ur).transpose() * grp;
    }
  }
};

}  // namespace casrl::snn::blocks
