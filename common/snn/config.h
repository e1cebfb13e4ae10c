#pragma once
// Widths of the CASRL spiking actor (SpikeGTr + ATF) and the GTrMean critic (spec §6.2, §6.5, §6.6).
#include <string>

namespace casrl::snn {

inline constexpr int kHostDim = 4;   // s = [d_g, phi, v_pref, r]
inline constexpr int kOtherDim = 7;  // one other agent's state

struct ActorConfig {
  int emb = 512;                  // E
  int heads = 8;                  // H
  int head_dim = 128;             // Dh (attention inner width I = H * Dh)
  int mlp_hidden = 512;           // M
  int atf = 512;                  // A
  int host_hidden = 32;           // O
  int fc2 = 256;                  // F
  int n_actions = 11;             // K
  int T = 3;                      // time steps per decision
  bool freeze_spike_mlp = false;  // true: mlp1/mlp2 get gradients but are never updated (reference defect 6.8.1)
  double gate_bias = 2.0;         // initial b_g of both gating units

  int inner() const { return heads * head_dim; }
};

struct CriticConfig {
  int emb = 512;
  int heads = 8;
  int head_dim = 128;
  int mlp_hidden = 512;
  int fc1 = 256;  // C1
  int fc2 = 128;  // C2
  double gate_bias = 2.0;
  double ln_eps = 1e-5;

  int inner() const { return heads * head_dim; }
};

// Preset "paper": spec §6.5. Preset "cpu": reduced widths for 2-core training.
ActorConfig actor_preset(const std::string& name);
CriticConfig critic_preset(const std::string& name);

// Throws UsageError naming the field when a width is not positive.
void validate(const ActorConfig& c);
void validate(const CriticConfig& c);

}  // namespace casrl::snn
