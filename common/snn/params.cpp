#include "snn/params.h"

#include <cstring>
#include <map>

#include "core/error.h"
#include "core/fs.h"

namespace casrl::snn {

std::string shape_string(const std::vector<int>& shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? "," : "") + std::to_string(shape[i]);
  return s + "]";
}

template <class S>
int ParamSet<S>::add(const std::string& name, std::vector<int> shape, double init_lo, double init_hi) {
  if (find(name) >= 0) throw Error("duplicate parameter name " + name);
  std::size_t n = 1;
  for (int d : shape) n *= static_cast<std::size_t>(d);
  Param<S> p;
  p.name = name;
  p.shape = std::move(shape);
  p.value.assign(n, S(0));
  p.grad.assign(n, S(0));
  p.init_lo = init_lo;
  p.init_hi = init_hi;
  params_.push_back(std::move(p));
  return static_cast<int>(params_.size() - 1);
}

template <class S>
int ParamSet<S>::find(const std::string& name) const {
  for (std::size_t i = 0; i < params_.size(); ++i) {
    if (params_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

template <class S>
Param<S>& ParamSet<S>::at(const std::string& name) {
  const int i = find(name);
  if (i < 0) throw InputError("unknown parameter " + name);
  return params_[static_cast<std::size_t>(i)];
}

template <class S>
const Param<S>& ParamSet<S>::at(const std::string& name) const {
  const int i = find(name);
  if (i < 0) throw InputError("unknown parameter " + name);
  return params_[static_cast<std::size_t>(i)];
}

template <class S>
std::size_t ParamSet<S>::count() const {
  std::size_t n = 0;
  for (const auto& p : params_) n += p.size();
  return n;
}

template <class S>
void ParamSet<S>::zero_grad() {
  for (auto& p : params_) std::fill(p.grad.begin(), p.grad.end(), S(0));
}

template <class S>
void ParamSet<S>::init_default(SplitMix64& rng) {
  for (auto& p : params_) {
    for (auto& v : p.value) {
      v = p.init_lo == p.init_hi ? static_cast<S>(p.init_lo) : static_cast<S>(rng.uniform(p.init_lo, p.init_hi));
    }
  }
}

template <class S>
template <class T>
void ParamSet<S>::copy_values_from(const ParamSet<T>& other) {
  for (auto& p : params_) {
    const int j = other.find(p.name);
    if (j < 0) throw InputError("copy_values_from: missing parameter " + p.name);
    const auto& q = other[static_cast<std::size_t>(j)];
    if (q.shape != p.shape) {
      throw InputError("copy_values_from: " + p.name + " has shape " + shape_string(q.shape) + ", expected " +
                       shape_string(p.shape));
    }
    for (std::size_t k = 0; k < p.value.size(); ++k) p.value[k] = static_cast<S>(q.value[k]);
    p.trainable = q.trainable;
  }
}

std::uint64_t fnv1a64(const void* data, std::size_t n, std::uint64_t h) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

namespace {

constexpr char kMagic[8] = {'C', 'A', 'S', 'R', 'L', 'P', 'R', 'M'};
constexpr std::uint32_t kVersion = 1;

template <class T>
void put(std::string& out, T v) {
  char buf[sizeof(T)];
  std::memcpy(buf, &v, sizeof(T));
  out.append(buf, sizeof(T));
}

class Reader {
 public:
  Reader(const std::string& data, std::size_t end, std::string file) : d_(data), end_(end), file_(std::move(file)) {}
  template <class T>
  T get(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, d_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string bytes(std::size_t n, const char* what) {
    need(n, what);
    std::string s = d_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  const char* ptr() const { return d_.data() + pos_; }
  void skip(std::size_t n, const char* what) {
    need(n, what);
    pos_ += n;
  }
  std::size_t pos() const { return pos_; }

 private:
  void need(std::size_t n, const char* what) {
    if (n > end_ - pos_) throw InputError(file_ + ": truncated parameter file while reading " + what);
  }
  const std::string& d_;
  std::size_t end_;
  std::string file_;
  std::size_t pos_ = 0;
};

}  // namespace

template <class S>
void save_params(const std::filesystem::path& path, const std::vector<const ParamSet<S>*>& sets) {
  std::string out(kMagic, sizeof(kMagic));
  put<std::uint32_t>(out, kVersion);
  put<std::uint32_t>(out, sizeof(S));
  std::uint64_t n = 0;
  for (const auto* s : sets) n += s->size();
  put<std::uint64_t>(out, n);
  for (const auto* s : sets) {
    for (const auto& p : s->all()) {
      put<std::uint32_t>(out, static_cast<std::uint32_t>(p.name.size()));
      out += p.name;
      put<std::uint32_t>(out, static_cast<std::uint32_t>(p.shape.size()));
      for (int d : p.shape) put<std::uint32_t>(out, static_cast<std::uint32_t>(d));
      out.append(reinterpret_cast<const char*>(p.value.data()), p.value.size() * sizeof(S));
    }
  }
  put<std::uint64_t>(out, fnv1a64(out.data(), out.size()));
  write_file_atomic(path, out);
}

template <class S>
void load_params(const std::filesystem::path& path, const std::vector<ParamSet<S>*>& into) {
  const std::string file = path.string();
  const std::string data = read_file(path);
  if (data.size() < sizeof(kMagic) + 8 + 8 + 8 || std::memcmp(data.data(), kMagic, sizeof(kMagic)) != 0) {
    throw InputError(file + ": not a casrl parameter file (bad magic or too short)");
  }
  const std::size_t body = data.size() - 8;
  std::uint64_t stored = 0;
  std::memcpy(&stored, data.data() + body, 8);
  if (fnv1a64(data.data(), body) != stored) throw InputError(file + ": checksum mismatch (corrupt or truncated file)");
  Reader r(data, body, file);
  r.skip(sizeof(kMagic), "magic");
  const auto version = r.get<std::uint32_t>("version");
  if (version != kVersion) throw InputError(file + ": unsupported parameter file version " + std::to_string(version));
  const auto scalar = r.get<std::uint32_t>("scalar size");
  if (scalar != 4 && scalar != 8) throw InputError(file + ": bad scalar size " + std::to_string(scalar));
  const auto n = r.get<std::uint64_t>("tensor count");
  struct Entry {
    std::vector<int> shape;
    const char* data;
    std::size_t count;
  };
  std::map<std::string, Entry> found;
  for (std::uint64_t t = 0; t < n; ++t) {
    const auto len = r.get<std::uint32_t>("name length");
    std::string name = r.bytes(len, "tensor name");
    const auto rank = r.get<std::uint32_t>("rank");
    if (rank > 8) throw InputError(file + ": tensor " + name + " has bad rank " + std::to_string(rank));
    Entry e;
    e.count = 1;
    for (std::uint32_t k = 0; k < rank; ++k) {
      const auto d = r.get<std::uint32_t>("shape");
      e.shape.push_back(static_cast<int>(d));
      e.count *= d;
    }
    e.data = r.ptr();
    r.skip(e.count * scalar, "tensor data");
    found[name] = e;
  }
  if (r.pos() != body) throw InputError(file + ": trailing bytes after the last tensor");
  for (auto* set : into) {
    for (auto& p : set->all()) {
      auto it = found.find(p.name);
      if (it == found.end()) throw InputError(file + ": missing tensor " + p.name);
      if (it->second.shape != p.shape) {
        throw InputError(file + ": tensor " + p.name + " has shape " + shape_string(it->second.shape) +
                         ", the network expects " + shape_string(p.shape));
      }
    }
  }
  for (auto* set : into) {
    for (auto& p : set->all()) {
      const Entry& e = found[p.name];
      for (std::size_t k = 0; k < e.count; ++k) {
        if (scalar == 4) {
          float v;
          std::memcpy(&v, e.data + k * 4, 4);
          p.value[k] = static_cast<S>(v);
        } else {
          double v;
          std::memcpy(&v, e.data + k * 8, 8);
          p.value[k] = static_cast<S>(v);
        }
      }
    }
  }
}

template class ParamSet<float>;
template class ParamSet<double>;
template void ParamSet<float>::copy_values_from(const ParamSet<double>&);
template void ParamSet<float>::copy_values_from(const ParamSet<float>&);
template void ParamSet<double>::copy_values_from(const ParamSet<double>&);
template void ParamSet<double>::copy_values_from(const ParamSet<float>&);
template void save_params(const std::filesystem::path&, const std::vector<const ParamSet<float>*>&);
template void save_params(const std::filesystem::path&, const std::vector<const ParamSet<double>*>&);
template void load_params(const std::filesystem::path&, const std::vector<ParamSet<float>*>&);
template void load_params(const std::filesystem::path&, const std::vector<ParamSet<double>*>&);

}  // namespace casrl::snn
