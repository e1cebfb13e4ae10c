#pragma once
// snn/blocks: the building blocks every network of common/snn is composed of (internal to the snn .cpp files;
// heavy Eigen templates). Each block registers its parameters (names fixed: checkpoints and fixtures depend on
// them), caches what its backward needs, and accumulates parameter gradients into the ParamSet in backward.
// Scratch buffers are members, reused between calls (no allocation once warm).
//   layout.h      Layout (sample-major), SeqLayout (step-major), packing, pooling, add_linear
//   neuron.h      reset neurons over T steps (forward; backward in detail/eigen_ops.h), ReLU
//   spike_linear.h  training products on binary spikes (sums of active weight / gradient rows, float)
//   gate.h        gating unit, spiking (Heaviside, erf surrogate) or smooth (sigmoid / tanh)
//   layer_norm.h  LayerNorm
//   attention.h   causal softmax attention; the spiking attention map (triangular caches)
//   trunk.h       SpikeGTr trunk, GTr trunk
//   lstm.h        LSTM layer (PyTorch or spiking cell)
//   heads.h       ATF / mean pooling into a Linear, spiking head H, ReLU head
//   nets.h        SpikeGtrNet (trunk -> pooling -> head H), GtrMeanNet (GTr trunk -> mean -> ReLU head)
#include "snn/blocks/heads.h"
#include "snn/blocks/lstm.h"
#include "snn/blocks/nets.h"
#include "snn/blocks/trunk.h"
