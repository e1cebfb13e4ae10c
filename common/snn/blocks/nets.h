#pragma once
// Whole encoders + heads, shared by the networks that differ only in names and widths:
//   SpikeGtrNet  SpikeGTr trunk -> pooling Linear (ATF: CASRL "spikegtr_atf"; mean: "spikegtr_mean") -> head H
//   GtrMeanNet   GTr trunk -> mean over the valid rows -> ReLU head (the GTrMean critic, K = 1; "gtr_dnn" actors)
#include "snn/blocks/heads.h"
#include "snn/blocks/trunk.h"

namespace casrl::snn::blocks {

template <class S>
struct SpikeGtrNet {
  SpikeGtrTrunk<S> trunk;
  PoolLinear<S> pool;
  SpikeHead<S> head;
  Layout lay;
  int T = 1;
  Mat<S> gcur, go2, gH, gX;

  // Names: actor.enc.*, then `pool_name` (actor.atf or actor.fc1), then actor.host / fc2 / out.
  void add_params(ParamSet<S>& ps, const ActorConfig& cfg, const std::string& pool_name, Pool mode) {
    T = cfg.T;
    trunk.add_params(ps, "actor.enc",
                     {cfg.emb, cfg.heads, cfg.head_dim, cfg.mlp_hidden, cfg.gate_bias, cfg.freeze_spike_mlp});
    pool.add_params(ps, pool_name, cfg.atf, cfg.emb, mode);
    head.add_params(ps, "actor", cfg.atf, cfg.host_hidden, cfg.fc2, cfg.n_actions);
  }
  void forward(const ParamSet<S>& ps, const Batch<S>& batch, std::vector<S>& logits) {
    lay.build(batch.lengths);
    const Mat<S>& o2 = trunk.forward(ps, lay, T, batch);
    head.forward(ps, T, batch, pool.forward(ps, lay, T, o2), logits);
  }
  void backward(ParamSet<S>& ps, const std::vector<S>& dlogits, std::vector<S>* dhost, std::vector<S>* dother) {
    head.backward(ps, dlogits, gcur, dhost != nullptr ? &gH : nullptr);
    pool.backward(ps, lay, gcur, go2);
    trunk.backward(ps, lay, go2, dother != nullptr ? &gX : nullptr);
    if (dhost != nullptr) unpack_host_grad(gH, *dhost);
    if (dother != nullptr) unpack_other_grad(lay, gX, *dother);
  }
  std::vector<LayerSpikes> counts(const std::string& pool_layer) const {
    std::vector<LayerSpikes> out;
    trunk.counts(lay, out);
    head.counts(pool_layer, out);
    return out;
  }
};

template <class S>
struct GtrMeanNet {
  GtrTrunk<S> trunk;
  ReluHead<S> head;
  Layout lay;
  std::vector<S> scale;
  Mat<S> pooled, gpool, go2, gH, gX;

  // Names: prefix.enc.*, prefix.fc1 / fc2 / out.
  void add_params(ParamSet<S>& ps, const std::string& prefix, const GtrTrunkConfig& tc, int fc1, int fc2, int k) {
    trunk.add_params(ps, prefix + ".enc", tc);
    head.add_params(ps, prefix, tc.emb, fc1, fc2, k);
  }
  // y [B, K]. A sample with no other agent pools to 0.
  void forward(const ParamSet<S>& ps, const Batch<S>& batch, std::vector<S>& y) {
    lay.build(batch.lengths);
    const Mat<S>& o2 = trunk.forward(ps, lay, batch);
    scale = mean_scale<S>(lay.len);
    pool_rows(lay, 1, o2, scale, pooled);
    head.forward(ps, batch, pooled, y);
  }
  void backward(ParamSet<S>& ps, const std::vector<S>& dy, std::vector<S>* dhost, std::vector<S>* dother) {
    head.backward(ps, dy, gpool, dhost != nullptr ? &gH : nullptr);
    pool_rows_back(lay, 1, gpool, scale, go2);
    trunk.backward(ps, lay, go2, dother != nullptr ? &gX : nullptr);
    if (dhost != nullptr) unpack_host_grad(gH, *dhost);
    if (dother != nullptr) unpack_other_grad(lay, gX, *dother);
  }
};

}  // namespace casrl::snn::blocks
