#include "snn/fixture.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "snn/actor.h"
#include "snn/critic.h"
#include "snn/ppo.h"

namespace casrl::snn {

using json = nlohmann::json;

bool CheckReport::pass() const {
  return std::all_of(lines.begin(), lines.end(), [](const CheckLine& l) { return l.pass; });
}

const CheckLine* CheckReport::worst() const {
  const CheckLine* w = nullptr;
  for (const auto& l : lines) {
    if (w == nullptr || l.error > w->error) w = &l;
  }
  return w;
}

namespace {

class Fixture {
 public:
  explicit Fixture(const std::filesystem::path& path) : file_(path.string()) {
    const std::string text = read_file(path);
    try {
      root_ = json::parse(text);
    } catch (const json::parse_error& e) {
      throw InputError(file_ + ": bad JSON: " + e.what());
    }
    const std::string fmt = str(node("format"), "format");
    if (fmt != "casrl-fixture-v1") throw InputError(file_ + ": unsupported format '" + fmt + "' (key format)");
  }

  const std::string& file() const { return file_; }
  const json& root() const { return root_; }

  // Node at a dotted path ("outputs.logits"); keys may contain dots only at the last level (parameter names).
  const json& node(const std::string& path) const { return node_in(root_, path, path); }
  bool has(const json& parent, const std::string& key) const { return parent.is_object() && parent.contains(key); }
  const json& child(const json& parent, const std::string& key, const std::string& where) const {
    if (!parent.is_object() || !parent.contains(key)) throw InputError(file_ + ": missing key '" + where + "'");
    return parent.at(key);
  }

  std::string str(const json& j, const std::string& where) const {
    if (!j.is_string()) throw InputError(file_ + ": key '" + where + "' is not a string");
    return j.get<std::string>();
  }
  double num(const json& j, const std::string& where) const {
    if (!j.is_number()) throw InputError(file_ + ": key '" + where + "' is not a number");
    return j.get<double>();
  }
  int integer(const json& j, const std::string& where) const {
    if (!j.is_number_integer()) throw InputError(file_ + ": key '" + where + "' is not an integer");
    return j.get<int>();
  }

  struct Tensor {
    std::vector<int> shape;
    std::vector<double> data;
  };
  Tensor tensor(const json& j, const std::string& where) const {
    Tensor t;
    if (!j.is_object() || !j.contains("shape") || !j.contains("data")) {
      throw InputError(file_ + ": key '" + where + "' is not a tensor {shape, data}");
    }
    std::size_t n = 1;
    for (const auto& d : j.at("shape")) {
      if (!d.is_number_integer() || d.get<int>() < 0) throw InputError(file_ + ": bad shape in '" + where + "'");
      t.shape.push_back(d.get<int>());
      n *= static_cast<std::size_t>(t.shape.back());
    }
    const auto& data = j.at("data");
    if (!data.is_array() || data.size() != n) {
      throw InputError(file_ + ": tensor '" + where + "' has " + std::to_string(data.is_array() ? data.size() : 0) +
                       " values, its shape " + shape_string(t.shape) + " needs " + std::to_string(n));
    }
    t.data.reserve(n);
    for (const auto& v : data) {
      if (!v.is_number()) throw InputError(file_ + ": non-numeric value in tensor '" + where + "'");
      t.data.push_back(v.get<double>());
    }
    return t;
  }
  Tensor tensor(const std::string& path) const { return tensor(node(path), path); }
  Tensor tensor_shaped(const std::string& path, const std::vector<int>& shape) const {
    Tensor t = tensor(path);
    if (t.shape != shape) {
      throw InputError(file_ + ": tensor '" + path + "' has shape " + shape_string(t.shape) + ", expected " +
                       shape_string(shape));
    }
    return t;
  }

 private:
  const json& node_in(const json& j, const std::string& path, const std::string& full) const {
    const auto dot = path.find('.');
    if (j.is_object() && j.contains(path)) return j.at(path);
    if (dot == std::string::npos) throw InputError(file_ + ": missing key '" + full + "'");
    const std::string head = path.substr(0, dot);
    if (!j.is_object() || !j.contains(head)) throw InputError(file_ + ": missing key '" + full + "'");
    return node_in(j.at(head), path.substr(dot + 1), full);
  }

  std::string file_;
  json root_;
};

FixtureConfig read_config(const Fixture& f) {
  FixtureConfig c;
  const auto& a = f.node("config.actor");
  auto ai = [&](const char* k) {
    return f.integer(f.child(a, k, std::string("config.actor.") + k), std::string("config.actor.") + k);
  };
  c.actor.emb = ai("emb");
  c.actor.heads = ai("heads");
  c.actor.head_dim = ai("head_dim");
  c.actor.mlp_hidden = ai("mlp_hidden");
  c.actor.atf = ai("atf");
  c.actor.host_hidden = ai("host_hidden");
  c.actor.fc2 = ai("fc2");
  c.actor.n_actions = ai("n_actions");
  c.actor.T = ai("T");
  if (f.has(a, "gru_bias")) c.actor.gate_bias = f.num(a.at("gru_bias"), "config.actor.gru_bias");
  const auto& cr = f.node("config.critic");
  auto ci = [&](const char* k) {
    return f.integer(f.child(cr, k, std::string("config.critic.") + k), std::string("config.critic.") + k);
  };
  c.critic.emb = ci("emb");
  c.critic.heads = ci("heads");
  c.critic.head_dim = ci("head_dim");
  c.critic.mlp_hidden = ci("mlp_hidden");
  c.critic.fc1 = ci("fc1");
  c.critic.fc2 = ci("fc2");
  if (f.has(cr, "ln_eps")) c.critic.ln_eps = f.num(cr.at("ln_eps"), "config.critic.ln_eps");
  if (f.has(cr, "gru_bias")) c.critic.gate_bias = f.num(cr.at("gru_bias"), "config.critic.gru_bias");
  try {
    validate(c.actor);
    validate(c.critic);
  } catch (const Error& e) {
    throw InputError(f.file() + ": " + e.what());
  }
  return c;
}

// max |a - r| / max |r| over the entries where mask is true (all when mask is empty).
template <class S>
CheckLine compare(const std::string& name, const std::vector<S>& ours, const std::vector<double>& ref,
                  const std::vector<char>& mask, double tol) {
  CheckLine l;
  l.name = name;
  if (ours.size() != ref.size()) {
    l.error = std::numeric_limits<double>::infinity();
    l.pass = false;
    return l;
  }
  double scale = 0.0, diff = 0.0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    if (!mask.empty() && mask[i] == 0) continue;
    ++l.count;
    scale = std::max(scale, std::abs(ref[i]));
    const double d = std::abs(static_cast<double>(ours[i]) - ref[i]);
    diff = std::isnan(d) ? std::numeric_limits<double>::infinity() : std::max(diff, d);
  }
  l.ref_scale = scale;
  l.error = scale > 0.0 ? diff / scale : diff;
  l.pass = l.error <= tol;
  return l;
}

CheckLine scalar_line(const std::string& name, double ours, double ref, double scale, double tol) {
  CheckLine l;
  l.name = name;
  l.count = 1;
  l.ref_scale = std::abs(scale);
  const double d = std::abs(ours - ref);
  l.error = std::isnan(d) ? std::numeric_limits<double>::infinity() : (l.ref_scale > 0.0 ? d / l.ref_scale : d);
  l.pass = l.error <= tol;
  return l;
}

// The grad_summaries check of a full-size file: every statistic relative to its natural scale.
template <class S>
CheckLine compare_summary(const Fixture& f, const std::string& name, const json& s, const std::vector<S>& g,
                          const std::vector<int>& shape, double tol) {
  const std::string where = "grad_summaries." + name;
  std::vector<int> rshape;
  for (const auto& d : f.child(s, "shape", where + ".shape")) rshape.push_back(d.get<int>());
  if (rshape != shape) {
    throw InputError(f.file() + ": '" + where + ".shape' is " + shape_string(rshape) + ", the network has " +
                     shape_string(shape));
  }
  double sum = 0, sum_abs = 0, l2 = 0, max_abs = 0;
  for (S v : g) {
    const double d = static_cast<double>(v);
    sum += d;
    sum_abs += std::abs(d);
    l2 += d * d;
    max_abs = std::max(max_abs, std::abs(d));
  }
  l2 = std::sqrt(l2);
  const double r_sum = f.num(f.child(s, "sum", where + ".sum"), where + ".sum");
  const double r_sum_abs = f.num(f.child(s, "sum_abs", where + ".sum_abs"), where + ".sum_abs");
  const double r_l2 = f.num(f.child(s, "l2", where + ".l2"), where + ".l2");
  const double r_max = f.num(f.child(s, "max_abs", where + ".max_abs"), where + ".max_abs");
  auto rel = [](double a, double r, double sc) {
    const double d = std::abs(a - r);
    return sc > 0.0 ? d / sc : d;
  };
  double err = std::max({rel(sum, r_sum, r_sum_abs), rel(sum_abs, r_sum_abs, r_sum_abs), rel(l2, r_l2, r_l2),
                         rel(max_abs, r_max, r_max)});
  const auto& idx = f.child(s, "sample_index", where + ".sample_index");
  const auto& val = f.child(s, "sample_value", where + ".sample_value");
  if (idx.size() != val.size())
    throw InputError(f.file() + ": '" + where + "' sample_index and sample_value differ in length");
  for (std::size_t k = 0; k < idx.size(); ++k) {
    const auto i = idx[k].get<std::size_t>();
    if (i >= g.size()) throw InputError(f.file() + ": '" + where + ".sample_index' out of range");
    err = std::max(err, rel(static_cast<double>(g[i]), val[k].get<double>(), r_max));
  }
  CheckLine l;
  l.name = "grad_summaries." + name;
  l.error = std::isnan(err) ? std::numeric_limits<double>::infinity() : err;
  l.ref_scale = r_max;
  l.count = g.size();
  l.pass = l.error <= tol;
  return l;
}

template <class S>
std::vector<S> cast(const std::vector<double>& v) {
  std::vector<S> out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = static_cast<S>(v[i]);
  return out;
}

}  // namespace

FixtureConfig fixture_config(const std::filesystem::path& file) { return read_config(Fixture(file)); }

template <class S>
CheckReport check_fixture(const std::filesystem::path& path, double tol) {
  const Fixture f(path);
  CheckReport rep;
  rep.file = f.file();
  rep.precision = sizeof(S) == 8 ? "double" : "float";
  rep.tol = tol;
  const FixtureConfig cfg = read_config(f);
  Actor<S> actor(cfg.actor);
  Critic<S> critic(cfg.critic);
  auto find_param = [&](const std::string& name) -> Param<S>* {
    if (int i = actor.params().find(name); i >= 0) return &actor.params()[static_cast<std::size_t>(i)];
    if (int i = critic.params().find(name); i >= 0) return &critic.params()[static_cast<std::size_t>(i)];
    return nullptr;
  };
  auto param = [&](const std::string& name) -> Param<S>& {
    Param<S>* p = find_param(name);
    if (p == nullptr) throw InputError(f.file() + ": the networks have no parameter " + name);
    return *p;
  };

  // Parameter names and shapes must agree both ways.
  const auto& order = f.node("param_order");
  const auto& shapes = f.node("param_shapes");
  std::size_t listed = 0;
  for (const auto& jn : order) {
    const std::string name = f.str(jn, "param_order");
    Param<S>* p = find_param(name);
    if (p == nullptr) throw InputError(f.file() + ": 'param_order' names " + name + ", which the networks do not have");
    std::vector<int> shape;
    for (const auto& d : f.child(shapes, name, "param_shapes." + name)) shape.push_back(d.get<int>());
    if (shape != p->shape) {
      throw InputError(f.file() + ": 'param_shapes." + name + "' is " + shape_string(shape) + " but the config gives " +
                       shape_string(p->shape));
    }
    ++listed;
  }
  if (listed != actor.params().size() + critic.params().size()) {
    throw InputError(f.file() + ": 'param_order' lists " + std::to_string(listed) + " tensors, the networks have " +
                     std::to_string(actor.params().size() + critic.params().size()));
  }

  // Weights: stored explicitly, or regenerated from the splitmix64 stream (README §6).
  const auto& explicit_node = f.node("explicit_params");
  if (!explicit_node.is_boolean()) throw InputError(f.file() + ": key 'explicit_params' is not a boolean");
  if (explicit_node.get<bool>()) {
    const auto& params = f.node("params");
    for (const auto& jn : order) {
      const std::string name = jn.get<std::string>();
      Param<S>& p = param(name);
      const auto t = f.tensor(f.child(params, name, "params." + name), "params." + name);
      if (t.shape != p.shape) throw InputError(f.file() + ": 'params." + name + "' has shape " + shape_string(t.shape));
      p.value = cast<S>(t.data);
    }
  } else {
    const auto& gen = f.node("generator");
    const auto& seed_node = f.child(gen, "param_seed", "generator.param_seed");
    if (!seed_node.is_number_unsigned() && !seed_node.is_number_integer()) {
      throw InputError(f.file() + ": 'generator.param_seed' is not an integer");
    }
    SplitMix64 rng(seed_node.get<std::uint64_t>());
    const auto& init = f.child(gen, "init", "generator.init");
    for (const auto& jn : order) {
      const std::string name = jn.get<std::string>();
      const auto& b = f.child(init, name, "generator.init." + name);
      if (!b.is_array() || b.size() != 2)
        throw InputError(f.file() + ": 'generator.init." + name + "' is not [lo, hi]");
      fill_uniform(param(name), rng, b[0].get<double>(), b[1].get<double>());
    }
  }

  // Inputs.
  const auto lt = f.tensor("inputs.lengths");
  if (lt.shape.size() != 1) throw InputError(f.file() + ": 'inputs.lengths' must be [B]");
  const int B = lt.shape[0];
  const auto ot = f.tensor("inputs.other");
  if (ot.shape.size() != 3 || ot.shape[0] != B || ot.shape[2] != kOtherDim) {
    throw InputError(f.file() + ": 'inputs.other' has shape " + shape_string(ot.shape) + ", expected [B, N_max, 7]");
  }
  const int N = ot.shape[1];
  const auto ht = f.tensor_shaped("inputs.host", {B, kHostDim});
  const int K = cfg.actor.n_actions;
  const auto coef_pi = f.tensor_shaped("inputs.coef_pi", {B, K});
  const auto coef_v = f.tensor_shaped("inputs.coef_v", {B});
  std::vector<int> lengths;
  for (double v : lt.data) lengths.push_back(static_cast<int>(v));
  Batch<S> batch;
  try {
    batch = Batch<S>::from_padded(B, N, cast<S>(ht.data), cast<S>(ot.data), lengths, "inputs");
  } catch (const Error& e) {
    throw InputError(f.file() + ": " + e.what());
  }

  auto add = [&](CheckLine l) { rep.lines.push_back(std::move(l)); };
  auto cmp = [&](const std::string& key, const std::vector<S>& ours, const std::vector<int>& shape,
                 const std::vector<char>& mask = {}) {
    const auto t = f.tensor_shaped(key, shape);
    add(compare(key, ours, t.data, mask, tol));
  };
  // Valid-position masks: the encoder runs only on i < lengths[b] here.
  auto pos_mask = [&](int F) {
    std::vector<char> m(static_cast<std::size_t>(B) * static_cast<std::size_t>(N) * static_cast<std::size_t>(F), 0);
    for (int b = 0; b < B; ++b) {
      for (int i = 0; i < batch.lengths[static_cast<std::size_t>(b)]; ++i) {
        for (int k = 0; k < F; ++k)
          m[(static_cast<std::size_t>(b) * static_cast<std::size_t>(N) + static_cast<std::size_t>(i)) *
                static_cast<std::size_t>(F) +
            static_cast<std::size_t>(k)] = 1;
      }
    }
    return m;
  };

  // Forward.
  std::vector<S> logits, value;
  actor.forward(batch, logits);
  critic.forward(batch, value);
  const auto logp = log_softmax(logits, K);
  const auto probs = softmax(logits, K);
  cmp("outputs.logits", logits, {B, K});
  cmp("outputs.probs", probs, {B, K});
  cmp("outputs.log_probs", logp, {B, K});
  cmp("outputs.value", value, {B, 1});
  double la = 0, lc = 0;
  for (std::size_t i = 0; i < logp.size(); ++i) la += coef_pi.data[i] * static_cast<double>(logp[i]);
  for (std::size_t b = 0; b < value.size(); ++b) lc += coef_v.data[b] * static_cast<double>(value[b]);
  const double ref_la = f.num(f.node("outputs.loss_actor_term"), "outputs.loss_actor_term");
  const double ref_lc = f.num(f.node("outputs.loss_critic_term"), "outputs.loss_critic_term");
  const double ref_l = f.num(f.node("outputs.loss"), "outputs.loss");
  add(scalar_line("outputs.loss_actor_term", la, ref_la, ref_la, tol));
  add(scalar_line("outputs.loss_critic_term", lc, ref_lc, ref_lc, tol));
  add(scalar_line("outputs.loss", la + lc, ref_l, std::max(std::abs(ref_la), std::abs(ref_lc)), tol));

  // Spike counts: exact integers.
  const auto& sc = f.node("outputs.spike_counts");
  for (const auto& l : actor.spike_counts()) {
    if (!f.has(sc, l.layer)) continue;
    const std::string where = "outputs.spike_counts." + l.layer;
    const auto& e = sc.at(l.layer);
    const double rc = f.num(f.child(e, "count", where + ".count"), where + ".count");
    const double rs = f.num(f.child(e, "slots", where + ".slots"), where + ".slots");
    CheckLine cl = scalar_line(where, static_cast<double>(l.count), rc, std::max(rc, 1.0), tol);
    if (static_cast<double>(l.slots) != rs) {
      cl.error = std::max(cl.error, std::abs(static_cast<double>(l.slots) - rs) / std::max(rs, 1.0));
    }
    cl.pass = cl.error <= tol && static_cast<double>(l.count) == rc && static_cast<double>(l.slots) == rs;
    add(cl);
  }

  // Per-step intermediates (small files), compared at valid positions / unmasked pairs.
  if (f.has(f.root(), "intermediates")) {
    const auto& steps = f.child(f.node("intermediates"), "steps", "intermediates.steps");
    if (!steps.is_array() || static_cast<int>(steps.size()) != cfg.actor.T) {
      throw InputError(f.file() + ": 'intermediates.steps' must have T entries");
    }
    const int E = cfg.actor.emb, I = cfg.actor.inner(), H = cfg.actor.heads;
    std::vector<char> att_mask(static_cast<std::size_t>(B) * static_cast<std::size_t>(H) * static_cast<std::size_t>(N) *
                                   static_cast<std::size_t>(N),
                               0);
    for (int b = 0; b < B; ++b) {
      for (int h = 0; h < H; ++h) {
        for (int i = 0; i < batch.lengths[static_cast<std::size_t>(b)]; ++i) {
          for (int j = 0; j <= i; ++j)
            att_mask[((static_cast<std::size_t>(b) * static_cast<std::size_t>(H) + static_cast<std::size_t>(h)) *
                          static_cast<std::size_t>(N) +
                      static_cast<std::size_t>(i)) *
                         static_cast<std::size_t>(N) +
                     static_cast<std::size_t>(j)] = 1;
        }
      }
    }
    struct Item {
      const char* name;
      std::vector<int> shape;
      std::vector<char> mask;
    };
    const std::vector<Item> items = {
        {"emb", {B, N, E}, pos_mask(E)},
        {"kv", {B, N, 2 * I}, pos_mask(2 * I)},
        {"q", {B, N, I}, pos_mask(I)},
        {"att", {B, H, N, N}, att_mask},
        {"a1", {B, N, E}, pos_mask(E)},
        {"o1", {B, N, E}, pos_mask(E)},
        {"m1", {B, N, cfg.actor.mlp_hidden}, pos_mask(cfg.actor.mlp_hidden)},
        {"m2", {B, N, E}, pos_mask(E)},
        {"o2", {B, N, E}, pos_mask(E)},
        {"atf_cur", {B, cfg.actor.atf}, {}},
        {"atf", {B, cfg.actor.atf}, {}},
        {"host", {B, cfg.actor.host_hidden}, {}},
        {"fc2", {B, cfg.actor.fc2}, {}},
        {"out_v", {B, K}, {}},
    };
    for (int t = 0; t < cfg.actor.T; ++t) {
      const auto& st = steps[static_cast<std::size_t>(t)];
      for (const auto& it : items) {
        const std::string where = "intermediates.steps[" + std::to_string(t) + "]." + it.name;
        if (!f.has(st, it.name)) continue;
        const auto ref = f.tensor(st.at(it.name), where);
        if (ref.shape != it.shape) {
          throw InputError(f.file() + ": '" + where + "' has shape " + shape_string(ref.shape) + ", expected " +
                           shape_string(it.shape));
        }
        add(compare("intermediates.t" + std::to_string(t) + "." + it.name, actor.intermediate(it.name, t, N), ref.data,
                    it.mask, tol));
      }
    }
  }

  // Backward of L = sum coef_pi * log_probs + sum coef_v * value.
  std::vector<S> dlogits(static_cast<std::size_t>(B) * static_cast<std::size_t>(K));
  for (int b = 0; b < B; ++b) {
    S csum = S(0);
    for (int k = 0; k < K; ++k) csum += static_cast<S>(coef_pi.data[static_cast<std::size_t>(b * K + k)]);
    for (int k = 0; k < K; ++k) {
      const auto i = static_cast<std::size_t>(b * K + k);
      dlogits[i] = static_cast<S>(coef_pi.data[i]) - probs[i] * csum;
    }
  }
  std::vector<S> dvalue = cast<S>(coef_v.data);
  actor.params().zero_grad();
  critic.params().zero_grad();
  std::vector<S> dah, dao, dch, dco;
  actor.backward(dlogits, &dah, &dao);
  critic.backward(dvalue, &dch, &dco);
  const bool has_grads = f.has(f.root(), "grads");
  const bool has_summ = f.has(f.root(), "grad_summaries");
  for (const auto& jn : order) {
    const std::string name = jn.get<std::string>();
    const Param<S>* p = &param(name);
    if (has_grads && f.has(f.node("grads"), name)) {
      const auto t = f.tensor(f.node("grads").at(name), "grads." + name);
      if (t.shape != p->shape) throw InputError(f.file() + ": 'grads." + name + "' has shape " + shape_string(t.shape));
      add(compare("grads." + name, p->grad, t.data, {}, tol));
    } else if (has_summ && f.has(f.node("grad_summaries"), name)) {
      add(compare_summary(f, name, f.node("grad_summaries").at(name), p->grad, p->shape, tol));
    } else {
      throw InputError(f.file() + ": no 'grads." + name + "' or 'grad_summaries." + name + "'");
    }
  }
  const std::vector<char> omask = pos_mask(kOtherDim);
  cmp("grads.input.actor.host", dah, {B, kHostDim});
  // The reference's layout: zero gradient at its padding rows.
  cmp("grads.input.actor.other", batch.padded(dao, kOtherDim, N), {B, N, kOtherDim});
  cmp("grads.input.critic.host", dch, {B, kHostDim});
  cmp("grads.input.critic.other", batch.padded(dco, kOtherDim, N), {B, N, kOtherDim});

  // PPO block on the stored logits and values (as leaves).
  {
    const auto& ppo = f.node("ppo");
    PpoCoefs coefs;
    coefs.clip = f.num(f.child(ppo, "clip", "ppo.clip"), "ppo.clip");
    coefs.value_coef = f.num(f.child(ppo, "value_coef", "ppo.value_coef"), "ppo.value_coef");
    coefs.entropy_coef = f.num(f.child(ppo, "entropy_coef", "ppo.entropy_coef"), "ppo.entropy_coef");
    const auto rl = f.tensor_shaped("outputs.logits", {B, K});
    const auto rv = f.tensor_shaped("outputs.value", {B, 1});
    const auto acts = f.tensor_shaped("ppo.actions", {B});
    std::vector<int> actions;
    for (double a : acts.data) actions.push_back(static_cast<int>(a));
    const auto res = ppo_objective(cast<S>(rl.data), K, actions, cast<S>(f.tensor_shaped("ppo.old_logp", {B}).data),
                                   cast<S>(f.tensor_shaped("ppo.adv", {B}).data),
                                   cast<S>(f.tensor_shaped("ppo.ret", {B}).data), cast<S>(rv.data), coefs);
    cmp("ppo.ratio", res.ratio, {B});
    for (const char* k : {"policy_loss", "value_loss", "entropy", "total"}) {
      const std::string key = std::string("ppo.") + k;
      const double r = f.num(f.node(key), key);
      const double ours = static_cast<double>(std::string(k) == "policy_loss"  ? res.policy_loss
                                              : std::string(k) == "value_loss" ? res.value_loss
                                              : std::string(k) == "entropy"    ? res.entropy
                                                                               : res.total);
      add(scalar_line(key, ours, r, r, tol));
    }
    cmp("ppo.grad_logits", res.grad_logits, {B, K});
    cmp("ppo.grad_value", res.grad_value, {B, 1});
  }
  return rep;
}

template CheckReport check_fixture<float>(const std::filesystem::path&, double);
template CheckReport check_fixture<double>(const std::filesystem::path&, double);

}  // namespace casrl::snn
