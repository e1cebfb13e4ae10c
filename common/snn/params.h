#pragma once
// Named parameter tensors with gradient buffers, their initialisation, and a versioned binary file format.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/rng.h"

namespace casrl::snn {

// One tensor, row-major; a Linear weight is [out, in] (y = W x + b).
template <class S>
struct Param {
  std::string name;
  std::vector<int> shape;
  std::vector<S> value;
  std::vector<S> grad;   // same size as value; accumulated by backward passes
  double init_lo = 0.0;  // default init U(init_lo, init_hi); lo == hi means the constant lo (no draw)
  double init_hi = 0.0;
  bool trainable = true;  // false: excluded from Adam and from gradient clipping (still gets gradients)

  std::size_t size() const { return value.size(); }
};

std::string shape_string(const std::vector<int>& shape);

// The fixture generator step (README §6): fills `p` row-major with lo + (hi - lo) * u drawn in double, rounded to S.
template <class S>
void fill_uniform(Param<S>& p, SplitMix64& rng, double lo, double hi) {
  for (auto& v : p.value) v = static_cast<S>(rng.uniform(lo, hi));
}

template <class S>
class ParamSet {
 public:
  // Adds a zero tensor; returns its index (stable for the life of the set). Names must be unique.
  int add(const std::string& name, std::vector<int> shape, double init_lo, double init_hi);

  std::size_t size() const { return params_.size(); }
  Param<S>& operator[](std::size_t i) { return params_[i]; }
  const Param<S>& operator[](std::size_t i) const { return params_[i]; }
  std::vector<Param<S>>& all() { return params_; }
  const std::vector<Param<S>>& all() const { return params_; }

  // Index of `name`, or -1.
  int find(const std::string& name) const;
  // Throws InputError when missing.
  Param<S>& at(const std::string& name);
  const Param<S>& at(const std::string& name) const;

  std::size_t count() const;  // total number of scalars
  void zero_grad();

  // PyTorch-style default init: every tensor drawn U(init_lo, init_hi) from `rng` in order.
  void init_default(SplitMix64& rng);

  // Copies values (and trainable flags) from a set with the same names and shapes, converting scalar type.
  template <class T>
  void copy_values_from(const ParamSet<T>& other);

 private:
  std::vector<Param<S>> params_;
};

// Versioned binary parameter file: magic "CASRLPRM", u32 version, u32 scalar bytes, u64 tensor count, per tensor
// (u32 name length, name, u32 rank, u32 dims..., data as little-endian scalars), then FNV-1a 64 over every byte before
// it. Saving is atomic (casrl::write_file_atomic). Loading checks the checksum first, then that every tensor of `into`
// is present with the same shape; throws InputError naming the file and the tensor. Values are converted to S.
template <class S>
void save_params(const std::filesystem::path& path, const std::vector<const ParamSet<S>*>& sets);
template <class S>
void load_params(const std::filesystem::path& path, const std::vector<ParamSet<S>*>& into);

std::uint64_t fnv1a64(const void* data, std::size_t n, std::uint64_t h = 0xcbf29ce484222325ULL);

}  // namespace casrl::snn
