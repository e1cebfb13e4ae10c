#pragma once
// Packs network inputs (observations or stored transitions) into the batch-first padded snn::Batch.
#include <vector>

#include "rl/experience.h"
#include "sim/observation.h"
#include "snn/batch.h"

namespace casrl::rl {

class BatchBuilder {
 public:
  void clear() {
    hosts_.clear();
    others_.clear();
    lengths_.clear();
  }
  void add(const sim::NetInput& in);   // uses the first in.n rows
  void add(const Transition& t);
  int size() const { return static_cast<int>(lengths_.size()); }
  // Builds the padded batch (N_max = longest n, at least 1; padding rows are zeros and never read).
  void build(snn::Batch<float>& out) const;

 private:
  std::vector<float> hosts_;
  std::vector<std::vector<float>> others_;
  std::vector<int> lengths_;
};

}  // namespace casrl::rl
