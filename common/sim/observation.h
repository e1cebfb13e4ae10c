#pragma once
// Observation of one host agent (spec §1.6, §1.7, §3): raw row and the network's normalised input.
#include <span>
#include <vector>

#include "sim/world.h"

namespace casrl::sim {

inline constexpr int kHostFields = 4;   // d_g, phi, v_pref, r
inline constexpr int kOtherFields = 7;  // p_par, p_orth, v_par, v_orth, r_o, r_h + r_o, surface distance
// The reference's raw padding row OTHER_AGENTS_INIT_STATE, which fills its rows beyond num_others. casrl never
// materialises it: the networks read only the valid rows (snn::Batch).
inline constexpr double kPadRow[kOtherFields] = {-10, -10, 0, 0, 0, 0, 10};

// Raw observation: what the reference's sensor writes (float64).
struct RawObservation {
  double is_learning = 0;
  int num_others = 0;  // observed others (<= max_others)
  double host[kHostFields] = {0, 0, 0, 0};
  std::vector<double> others;  // num_others rows of 7, closest first
};

// Fills `out` for host `h`, observing at most `max_others` other agents (spec 1.6 sort and padding).
void observe(const World& world, int h, int max_others, RawObservation& out);

// How the raw row is normalised: training rounds the raw row to float32 and normalises in float32;
// evaluation normalises in float64 and then casts (spec 1.11.5).
enum class NormPrecision { kTrain, kEval };

// Writes the network input of one agent: host [4] and its num_others rows [num_others x 7] (valid rows only;
// `others` must have exactly that size, e.g. a snn::Batch slot).
void normalize(const RawObservation& raw, NormPrecision precision, std::span<float> host, std::span<float> others);

// The same for one agent on its own (tests, tools).
struct NetInput {
  float host[kHostFields] = {0, 0, 0, 0};
  int n = 0;
  std::vector<float> others;  // n rows of 7
};
void normalize(const RawObservation& raw, NormPrecision precision, NetInput& out);

}  // namespace casrl::sim
