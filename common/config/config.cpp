#include "config/config.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <google/protobuf/text_format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "core/error.h"
#include "core/fs.h"
#include "snn/net.h"
#include "snn/params.h"

namespace casrl::config {

namespace pb = google::protobuf;

namespace {

void set_schedule(pb::RepeatedPtrField<ScheduleStep>* s, std::initializer_list<std::pair<std::int64_t, double>> steps) {
  s->Clear();
  for (const auto& [from, value] : steps) {
    auto* e = s->Add();
    e->set_from_update(from);
    e->set_value(value);
  }
}

void set_curriculum(TrainConfig& c, std::initializer_list<std::pair<std::int64_t, int>> stages) {
  c.clear_curriculum();
  for (const auto& [from, n] : stages) {
    auto* e = c.add_curriculum();
    e->set_from_update(from);
    e->set_max_agents(n);
  }
}

void set_actor(TrainConfig& c, int emb, int heads, int head_dim, int mlp, int atf, int host, int fc2, int T) {
  auto* a = c.mutable_actor();
  a->set_encoder("spikegtr_atf");
  a->set_emb(emb);
  a->set_heads(heads);
  a->set_head_dim(head_dim);
  a->set_mlp_hidden(mlp);
  a->set_atf(atf);
  a->set_host_hidden(host);
  a->set_fc2(fc2);
  a->set_time_steps(T);
  a->set_freeze_spike_mlp(false);
  a->set_gate_bias(2.0);
}

void set_critic(TrainConfig& c, int emb, int heads, int head_dim, int mlp, int fc1, int fc2) {
  auto* k = c.mutable_critic();
  k->set_kind("gtr_mean");
  k->set_emb(emb);
  k->set_heads(heads);
  k->set_head_dim(head_dim);
  k->set_mlp_hidden(mlp);
  k->set_fc1(fc1);
  k->set_fc2(fc2);
}

// Spec §6.5 widths and the §7.1 / §5 / §1.9 constants of the reference training scripts.
TrainConfig paper_preset() {
  TrainConfig c;
  c.set_preset("paper");
  c.set_seed(1);
  set_actor(c, 512, 8, 128, 512, 512, 32, 256, 3);
  set_critic(c, 512, 8, 128, 512, 256, 128);
  auto* p = c.mutable_ppo();
  p->set_num_envs(16);
  p->set_t_train(32);
  p->set_memory_size(1024);
  p->set_minibatch_size(0);  // full memory per epoch
  p->set_epochs(10);
  p->set_gamma(0.99);
  p->set_gae_lambda(0.95);
  p->set_clip(0.2);
  p->set_value_coef(1.0);
  p->set_entropy_coef(0.02);
  p->set_max_grad_norm(0.5);
  // Stage 1 steps down at 5000 / 10000 / 20000; stage 2 (from 25000) holds 2e-5.
  set_schedule(p->mutable_lr(), {{0, 2e-4}, {5000, 1e-4}, {10000, 5e-5}, {20000, 2e-5}, {25000, 2e-5}});
  // The reference counter starts at 1 (0.2 for updates 1-199); from_update 0 makes update 0 defined too.
  set_schedule(p->mutable_omega_g(), {{0, 0.2}, {200, 0.08}});
  p->set_adam_beta1(0.9);
  p->set_adam_beta2(0.999);
  p->set_adam_eps(1e-8);
  auto* s = c.mutable_scenario();
  s->set_family("mixed");
  s->set_min_agents(2);
  s->set_p_swap(0.15);
  s->set_p_circle(0.15);
  s->set_min_speed_mps(0.5);
  s->set_max_speed_mps(2.0);
  s->set_min_radius_m(0.2);
  s->set_max_radius_m(0.8);
  s->set_random_heading(true);
  s->mutable_mix()->set_noncooperative(0.05);
  s->mutable_mix()->set_learning(0.90);
  s->mutable_mix()->set_static_agents(0.05);
  auto* w = c.mutable_world();
  w->set_dt_s(0.2);
  w->set_max_time_ratio(2.5);
  w->set_omega_c(0.5);
  set_curriculum(c, {{0, 4}, {25000, 10}});
  c.set_updates(50000);
  c.set_checkpoint_every(1000);
  c.set_threads(2);
  c.set_eval_episodes(0);
  c.set_eval_every(1000);
  return c;
}

// Same method, reduced widths: a starting point for 2-core training (to be tuned and documented, D6).
TrainConfig cpu_preset() {
  TrainConfig c = paper_preset();
  c.set_preset("cpu");
  set_actor(c, 64, 4, 16, 64, 64, 16, 64, 3);
  set_critic(c, 64, 4, 16, 64, 64, 32);
  // The run behind models/casrl-cpu.ckpt (docs/results.md): stage 1 (2-4 agents) for the first 5000 updates.
  set_schedule(c.mutable_ppo()->mutable_lr(), {{0, 3e-4}, {3000, 1e-4}});
  set_curriculum(c, {{0, 4}, {5000, 10}});
  c.set_updates(10000);
  c.set_checkpoint_every(50);
  c.set_eval_episodes(100);
  c.set_eval_every(100);
  return c;
}

// About a minute of training in CI: exercises every code path, learns nothing useful.
TrainConfig tiny_preset() {
  TrainConfig c = paper_preset();
  c.set_preset("tiny");
  set_actor(c, 16, 2, 8, 16, 16, 8, 16, 3);
  set_critic(c, 16, 2, 8, 16, 16, 8);
  auto* p = c.mutable_ppo();
  p->set_num_envs(8);
  p->set_t_train(16);
  p->set_memory_size(256);
  p->set_epochs(4);
  set_schedule(p->mutable_lr(), {{0, 1e-3}});
  c.mutable_scenario()->set_min_agents(2);
  set_curriculum(c, {{0, 2}});
  c.set_updates(60);
  c.set_checkpoint_every(20);
  c.set_threads(1);
  c.set_eval_episodes(0);
  c.set_eval_every(20);
  return c;
}

std::string join(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) out += (i ? sep : "") + v[i];
  return out;
}

// First error of a text parse, as "source:line:col: message" (1-based like compilers print).
class FirstErrorCollector : public pb::io::ErrorCollector {
 public:
  explicit FirstErrorCollector(std::string source) : source_(std::move(source)) {}
  void AddError(int line, pb::io::ColumnNumber column, const std::string& message) override {
    if (!message_.empty()) return;
    message_ = source_;
    if (line >= 0) message_ += ":" + std::to_string(line + 1) + ":" + std::to_string(column + 1);
    message_ += ": " + message;
  }
  void AddWarning(int, pb::io::ColumnNumber, const std::string&) override {}
  const std::string& message() const { return message_; }

 private:
  std::string source_;
  std::string message_;
};

void parse_into(pb::Message& msg, const std::string& text, const std::string& source, bool merge) {
  FirstErrorCollector errors(source);
  pb::TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  const bool ok = merge ? parser.MergeFromString(text, &msg) : parser.ParseFromString(text, &msg);
  if (!ok) throw UsageError(errors.message().empty() ? source + ": cannot parse configuration" : errors.message());
}

// Clears in `dst` every repeated field that `src` sets (recursing into message fields `src` has).
void clear_repeated_set_in(const pb::Message& src, pb::Message& dst) {
  const auto* refl = src.GetReflection();
  std::vector<const pb::FieldDescriptor*> fields;
  refl->ListFields(src, &fields);
  for (const auto* f : fields) {
    if (f->is_repeated()) {
      dst.GetReflection()->ClearField(&dst, f);
    } else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
      clear_repeated_set_in(refl->GetMessage(src, f), *dst.GetReflection()->MutableMessage(&dst, f));
    }
  }
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

[[noreturn]] void bad_value(const std::string& key, const std::string& value, const std::string& expected) {
  throw UsageError("bad value '" + value + "' for configuration key '" + key + "': expected " + expected);
}

template <class T>
T parse_int(const std::string& key, const std::string& value) {
  T v{};
  const char* b = value.data();
  const char* e = b + value.size();
  if (std::is_unsigned_v<T> && !value.empty() && value[0] == '-') bad_value(key, value, "a non-negative integer");
  if (!value.empty() && value[0] == '+') ++b;
  const auto r = std::from_chars(b, e, v);
  if (r.ec == std::errc::result_out_of_range) bad_value(key, value, "an integer in range");
  if (r.ec != std::errc() || r.ptr != e || b == e) bad_value(key, value, "an integer");
  return v;
}

double parse_double(const std::string& key, const std::string& value) {
  double v = 0.0;
  const char* b = value.data();
  const char* e = b + value.size();
  if (!value.empty() && value[0] == '+') ++b;
  const auto r = std::from_chars(b, e, v);
  if (r.ec != std::errc() || r.ptr != e || b == e || !std::isfinite(v)) bad_value(key, value, "a finite number");
  return v;
}

void set_scalar(pb::Message& m, const pb::FieldDescriptor* f, const std::string& key, const std::string& value) {
  const auto* r = m.GetReflection();
  using FD = pb::FieldDescriptor;
  const bool rep = f->is_repeated();
  switch (f->cpp_type()) {
    case FD::CPPTYPE_INT32: {
      const auto v = parse_int<std::int32_t>(key, value);
      rep ? r->AddInt32(&m, f, v) : r->SetInt32(&m, f, v);
      return;
    }
    case FD::CPPTYPE_INT64: {
      const auto v = parse_int<std::int64_t>(key, value);
      rep ? r->AddInt64(&m, f, v) : r->SetInt64(&m, f, v);
      return;
    }
    case FD::CPPTYPE_UINT32: {
      const auto v = parse_int<std::uint32_t>(key, value);
      rep ? r->AddUInt32(&m, f, v) : r->SetUInt32(&m, f, v);
      return;
    }
    case FD::CPPTYPE_UINT64: {
      const auto v = parse_int<std::uint64_t>(key, value);
      rep ? r->AddUInt64(&m, f, v) : r->SetUInt64(&m, f, v);
      return;
    }
    case FD::CPPTYPE_DOUBLE: {
      const double v = parse_double(key, value);
      rep ? r->AddDouble(&m, f, v) : r->SetDouble(&m, f, v);
      return;
    }
    case FD::CPPTYPE_FLOAT: {
      const auto v = static_cast<float>(parse_double(key, value));
      rep ? r->AddFloat(&m, f, v) : r->SetFloat(&m, f, v);
      return;
    }
    case FD::CPPTYPE_BOOL: {
      bool v = false;
      if (value == "true" || value == "1" || value == "yes" || value == "on") {
        v = true;
      } else if (!(value == "false" || value == "0" || value == "no" || value == "off")) {
        bad_value(key, value, "true or false");
      }
      rep ? r->AddBool(&m, f, v) : r->SetBool(&m, f, v);
      return;
    }
    case FD::CPPTYPE_STRING:
      rep ? r->AddString(&m, f, value) : r->SetString(&m, f, value);
      return;
    case FD::CPPTYPE_ENUM: {
      const auto* ev = f->enum_type()->FindValueByName(value);
      if (ev == nullptr) bad_value(key, value, "one of the names of " + f->enum_type()->name());
      rep ? r->AddEnum(&m, f, ev) : r->SetEnum(&m, f, ev);
      return;
    }
    case FD::CPPTYPE_MESSAGE: break;
  }
  bad_value(key, value, "a scalar");
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const auto pos = s.find(sep, start);
    out.push_back(trim(s.substr(start, pos == std::string::npos ? std::string::npos : pos - start)));
    if (pos == std::string::npos) break;
    start = pos + 1;
  }
  return out;
}

std::string field_names(const pb::Descriptor* d) {
  std::vector<std::string> names;
  for (int i = 0; i < d->field_count(); ++i) names.push_back(d->field(i)->name());
  return join(names);
}

// ---- validation ----

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  // Shortest representation that reads back exactly, for readable messages.
  for (int prec = 1; prec <= 17; ++prec) {
    char b2[64];
    std::snprintf(b2, sizeof b2, "%.*g", prec, v);
    if (std::strtod(b2, nullptr) == v) return b2;
  }
  return buf;
}

void require_positive(const std::string& key, std::int64_t v) {
  if (v <= 0) throw UsageError(key + " = " + std::to_string(v) + " must be > 0");
}
void require_at_least(const std::string& key, std::int64_t v, std::int64_t lo) {
  if (v < lo) throw UsageError(key + " = " + std::to_string(v) + " must be >= " + std::to_string(lo));
}
// Range check with open / closed ends, printed in interval notation.
void require_range(const std::string& key, double v, double lo, bool lo_open, double hi, bool hi_open) {
  const bool ok = (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  if (!ok) {
    const std::string hi_s = std::isinf(hi) ? "inf" : num(hi);
    throw UsageError(key + " = " + num(v) + " is out of range " + (lo_open ? "(" : "[") + num(lo) + ", " + hi_s +
                     (hi_open || std::isinf(hi) ? ")" : "]"));
  }
}
constexpr double kInf = std::numeric_limits<double>::infinity();

// Every double of the message tree must be finite; names the first offender by its dotted key.
void require_finite(const pb::Message& m, const std::string& prefix) {
  const auto* r = m.GetReflection();
  std::vector<const pb::FieldDescriptor*> fields;
  r->ListFields(m, &fields);
  for (const auto* f : fields) {
    const std::string key = prefix.empty() ? f->name() : prefix + "." + f->name();
    using FD = pb::FieldDescriptor;
    if (f->is_repeated()) {
      for (int i = 0; i < r->FieldSize(m, f); ++i) {
        const std::string k = key + "[" + std::to_string(i) + "]";
        if (f->cpp_type() == FD::CPPTYPE_MESSAGE) require_finite(r->GetRepeatedMessage(m, f, i), k);
        if (f->cpp_type() == FD::CPPTYPE_DOUBLE && !std::isfinite(r->GetRepeatedDouble(m, f, i))) {
          throw UsageError(k + " = " + num(r->GetRepeatedDouble(m, f, i)) + " is not a finite number");
        }
      }
    } else if (f->cpp_type() == FD::CPPTYPE_MESSAGE) {
      require_finite(r->GetMessage(m, f), key);
    } else if (f->cpp_type() == FD::CPPTYPE_DOUBLE && !std::isfinite(r->GetDouble(m, f))) {
      throw UsageError(key + " = " + num(r->GetDouble(m, f)) + " is not a finite number");
    }
  }
}

template <class Steps>
void require_steps_ordered(const std::string& key, const Steps& steps) {
  if (steps.empty()) throw UsageError(key + " is empty (needs at least one step from update 0)");
  if (steps[0].from_update() != 0) {
    throw UsageError(key + "[0].from_update = " + std::to_string(steps[0].from_update()) + " must be 0");
  }
  for (int i = 1; i < steps.size(); ++i) {
    if (steps[i].from_update() <= steps[i - 1].from_update()) {
      throw UsageError(key + "[" + std::to_string(i) + "].from_update = " + std::to_string(steps[i].from_update()) +
                       " must be greater than the previous step's " + std::to_string(steps[i - 1].from_update()));
    }
  }
}

void require_known(const std::string& key, const std::string& v, const std::vector<std::string>& known) {
  if (std::find(known.begin(), known.end(), v) == known.end()) {
    throw UsageError(key + " = '" + v + "' is not known (available: " + join(known) + ")");
  }
}

// ---- text printing: every field, defaults included, so a saved file does not depend on a preset ----

std::string quote(const std::string& s) {
  std::string out = "\"";
  for (const unsigned char ch : s) {
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += static_cast<char>(ch);
    } else if (ch < 0x20 || ch >= 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\%03o", ch);
      out += buf;
    } else {
      out += static_cast<char>(ch);
    }
  }
  return out + "\"";
}

std::string scalar_text(const pb::Message& m, const pb::FieldDescriptor* f, int index) {
  const auto* r = m.GetReflection();
  using FD = pb::FieldDescriptor;
  const bool rep = f->is_repeated();
  switch (f->cpp_type()) {
    case FD::CPPTYPE_INT32: return std::to_string(rep ? r->GetRepeatedInt32(m, f, index) : r->GetInt32(m, f));
    case FD::CPPTYPE_INT64: return std::to_string(rep ? r->GetRepeatedInt64(m, f, index) : r->GetInt64(m, f));
    case FD::CPPTYPE_UINT32: return std::to_string(rep ? r->GetRepeatedUInt32(m, f, index) : r->GetUInt32(m, f));
    case FD::CPPTYPE_UINT64: return std::to_string(rep ? r->GetRepeatedUInt64(m, f, index) : r->GetUInt64(m, f));
    case FD::CPPTYPE_DOUBLE: return num(rep ? r->GetRepeatedDouble(m, f, index) : r->GetDouble(m, f));
    case FD::CPPTYPE_FLOAT:
      return num(static_cast<double>(rep ? r->GetRepeatedFloat(m, f, index) : r->GetFloat(m, f)));
    case FD::CPPTYPE_BOOL: return (rep ? r->GetRepeatedBool(m, f, index) : r->GetBool(m, f)) ? "true" : "false";
    case FD::CPPTYPE_STRING: return quote(rep ? r->GetRepeatedString(m, f, index) : r->GetString(m, f));
    case FD::CPPTYPE_ENUM: return (rep ? r->GetRepeatedEnum(m, f, index) : r->GetEnum(m, f))->name();
    case FD::CPPTYPE_MESSAGE: break;
  }
  return "";
}

bool has_message_fields(const pb::Descriptor* d) {
  for (int i = 0; i < d->field_count(); ++i) {
    if (d->field(i)->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE || d->field(i)->is_repeated()) return true;
  }
  return false;
}

void print_message(const pb::Message& m, int indent, std::string& out) {
  const auto* d = m.GetDescriptor();
  const auto* r = m.GetReflection();
  const std::string pad(static_cast<std::size_t>(indent) * 2, ' ');
  for (int i = 0; i < d->field_count(); ++i) {
    const auto* f = d->field(i);
    const bool is_msg = f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE;
    if (f->is_repeated()) {
      for (int k = 0; k < r->FieldSize(m, f); ++k) {
        if (is_msg && !has_message_fields(f->message_type())) {
          // Flat messages (schedule steps) on one line each.
          const auto& sub = r->GetRepeatedMessage(m, f, k);
          out += pad + f->name() + " {";
          for (int j = 0; j < f->message_type()->field_count(); ++j) {
            const auto* g = f->message_type()->field(j);
            out += " " + g->name() + ": " + scalar_text(sub, g, 0);
          }
          out += " }\n";
        } else if (is_msg) {
          out += pad + f->name() + " {\n";
          print_message(r->GetRepeatedMessage(m, f, k), indent + 1, out);
          out += pad + "}\n";
        } else {
          out += pad + f->name() + ": " + scalar_text(m, f, k) + "\n";
        }
      }
    } else if (is_msg) {
      out += pad + f->name() + " {\n";
      print_message(r->GetMessage(m, f), indent + 1, out);
      out += pad + "}\n";
    } else {
      out += pad + f->name() + ": " + scalar_text(m, f, 0) + "\n";
    }
  }
}

}  // namespace

std::vector<std::string> preset_names() { return {"paper", "cpu", "tiny"}; }

TrainConfig preset(const std::string& name) {
  if (name == "paper") return paper_preset();
  if (name == "cpu") return cpu_preset();
  if (name == "tiny") return tiny_preset();
  throw UsageError("unknown preset '" + name + "' (available: " + join(preset_names()) + ")");
}

TrainConfig parse_text(const std::string& text, const std::string& source) {
  TrainConfig c;
  parse_into(c, text, source, /*merge=*/false);
  return c;
}

TrainConfig load_file(const std::string& path) { return parse_text(read_file(path), path); }

void merge_text(TrainConfig& base, const std::string& text, const std::string& source) {
  // A strict parse first: syntax errors with positions, and fields given twice are errors.
  const TrainConfig parsed = parse_text(text, source);
  TrainConfig merged = base;
  clear_repeated_set_in(parsed, merged);
  // Merging the text (not the parsed message) also applies fields set to their default value (0, false, "").
  parse_into(merged, text, source, /*merge=*/true);
  base = std::move(merged);
}

void merge_file(TrainConfig& base, const std::string& path) { merge_text(base, read_file(path), path); }

TrainConfig compose(const std::string& preset_name, const std::string& file, const std::vector<std::string>& overrides) {
  TrainConfig cfg = preset(preset_name);
  if (!file.empty()) merge_file(cfg, file);
  for (const auto& o : overrides) apply_override(cfg, o);
  validate(cfg);
  return cfg;
}

void apply_override(TrainConfig& cfg, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos) {
    throw UsageError("override '" + assignment + "' is not of the form key=value (e.g. ppo.epochs=4)");
  }
  const std::string key = trim(assignment.substr(0, eq));
  const std::string value = trim(assignment.substr(eq + 1));
  TrainConfig work = cfg;  // only commit a fully applied override
  pb::Message* m = &work;
  const pb::FieldDescriptor* f = nullptr;
  const auto parts = split(key, '.');
  std::string walked;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    f = m->GetDescriptor()->FindFieldByName(parts[i]);
    if (f == nullptr) {
      throw UsageError("unknown configuration key '" + key + "' (keys" + (walked.empty() ? "" : " under '" + walked + "'") +
                       ": " + field_names(m->GetDescriptor()) + ")");
    }
    walked += (walked.empty() ? "" : ".") + parts[i];
    if (i + 1 < parts.size()) {
      if (f->is_repeated() || f->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE) {
        throw UsageError("unknown configuration key '" + key + "' ('" + walked + "' has no sub-keys)");
      }
      m = m->GetReflection()->MutableMessage(m, f);
    }
  }
  const auto* r = m->GetReflection();
  const bool is_msg = f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE;
  if (!value.empty() && value.front() == '{') {
    // Text format for a message, e.g. scenario.mix={learning: 1} (a repeated field gets one more entry).
    if (!is_msg || value.back() != '}') bad_value(key, value, is_msg ? "{...} text format" : "a scalar");
    pb::Message* sub = f->is_repeated() ? r->AddMessage(m, f) : r->MutableMessage(m, f);
    parse_into(*sub, value.substr(1, value.size() - 2), "override '" + key + "'", /*merge=*/true);
  } else if (f->is_repeated()) {
    r->ClearField(m, f);
    if (!value.empty()) {
      for (const auto& item : split(value, ',')) {
        if (!is_msg) {
          set_scalar(*m, f, key, item);
          continue;
        }
        // Steps as from:value pairs, e.g. ppo.lr=0:3e-4,2000:1e-4 or curriculum=0:4,3000:10.
        const auto* d = f->message_type();
        const auto kv = split(item, ':');
        if (kv.size() != 2 || d->field_count() != 2 || kv[0].empty() || kv[1].empty()) {
          bad_value(key, value, "from_update:value pairs separated by commas, e.g. 0:3e-4,2000:1e-4");
        }
        pb::Message* e = r->AddMessage(m, f);
        set_scalar(*e, d->field(0), key, kv[0]);
        set_scalar(*e, d->field(1), key, kv[1]);
      }
    }
  } else if (is_msg) {
    bad_value(key, value, "{...} text format (or set one of its keys: " + field_names(f->message_type()) + ")");
  } else {
    set_scalar(*m, f, key, value);
  }
  cfg = std::move(work);
}

void validate(const TrainConfig& c) {
  require_finite(c, "");
  const auto& a = c.actor();
  require_known("actor.encoder", a.encoder(), snn::actor_encoders());
  require_positive("actor.emb", a.emb());
  require_positive("actor.heads", a.heads());
  require_positive("actor.head_dim", a.head_dim());
  require_positive("actor.mlp_hidden", a.mlp_hidden());
  require_positive("actor.atf", a.atf());
  require_positive("actor.host_hidden", a.host_hidden());
  require_positive("actor.fc2", a.fc2());
  require_positive("actor.time_steps", a.time_steps());
  const auto& k = c.critic();
  require_known("critic.kind", k.kind(), snn::critic_kinds());
  require_positive("critic.emb", k.emb());
  require_positive("critic.heads", k.heads());
  require_positive("critic.head_dim", k.head_dim());
  require_positive("critic.mlp_hidden", k.mlp_hidden());
  require_positive("critic.fc1", k.fc1());
  require_positive("critic.fc2", k.fc2());

  const auto& p = c.ppo();
  require_positive("ppo.num_envs", p.num_envs());
  require_positive("ppo.t_train", p.t_train());
  require_positive("ppo.memory_size", p.memory_size());
  require_at_least("ppo.minibatch_size", p.minibatch_size(), 0);
  if (p.minibatch_size() > p.memory_size()) {
    throw UsageError("ppo.minibatch_size = " + std::to_string(p.minibatch_size()) + " exceeds ppo.memory_size = " +
                     std::to_string(p.memory_size()) + " (0 means the whole memory)");
  }
  require_positive("ppo.epochs", p.epochs());
  require_range("ppo.gamma", p.gamma(), 0, true, 1, false);
  require_range("ppo.gae_lambda", p.gae_lambda(), 0, false, 1, false);
  require_range("ppo.clip", p.clip(), 0, true, kInf, true);
  require_range("ppo.value_coef", p.value_coef(), 0, false, kInf, true);
  require_range("ppo.entropy_coef", p.entropy_coef(), 0, false, kInf, true);
  require_range("ppo.max_grad_norm", p.max_grad_norm(), 0, true, kInf, true);
  require_range("ppo.adam_beta1", p.adam_beta1(), 0, false, 1, true);
  require_range("ppo.adam_beta2", p.adam_beta2(), 0, false, 1, true);
  require_range("ppo.adam_eps", p.adam_eps(), 0, true, kInf, true);
  require_steps_ordered("ppo.lr", p.lr());
  for (int i = 0; i < p.lr_size(); ++i) {
    require_range("ppo.lr[" + std::to_string(i) + "].value", p.lr(i).value(), 0, true, kInf, true);
  }
  require_steps_ordered("ppo.omega_g", p.omega_g());
  for (int i = 0; i < p.omega_g_size(); ++i) {
    require_range("ppo.omega_g[" + std::to_string(i) + "].value", p.omega_g(i).value(), 0, false, kInf, true);
  }

  const auto& s = c.scenario();
  try {
    sim::parse_family(s.family());
  } catch (const UsageError&) {
    throw UsageError("scenario.family = '" + s.family() + "' is not known (available: mixed, random, circle, swap)");
  }
  require_at_least("scenario.min_agents", s.min_agents(), 2);
  require_range("scenario.p_swap", s.p_swap(), 0, false, 1, false);
  require_range("scenario.p_circle", s.p_circle(), 0, false, 1, false);
  require_range("scenario.p_swap + scenario.p_circle", s.p_swap() + s.p_circle(), 0, false, 1, false);
  require_range("scenario.min_speed_mps", s.min_speed_mps(), 0, true, kInf, true);
  require_range("scenario.min_radius_m", s.min_radius_m(), 0, true, kInf, true);
  if (s.max_speed_mps() < s.min_speed_mps() || !std::isfinite(s.max_speed_mps())) {
    throw UsageError("scenario.max_speed_mps = " + num(s.max_speed_mps()) + " must be >= scenario.min_speed_mps = " +
                     num(s.min_speed_mps()));
  }
  if (s.max_radius_m() < s.min_radius_m()) {
    throw UsageError("scenario.max_radius_m = " + num(s.max_radius_m()) + " must be >= scenario.min_radius_m = " +
                     num(s.min_radius_m()));
  }
  require_range("scenario.mix.noncooperative", s.mix().noncooperative(), 0, false, 1, false);
  require_range("scenario.mix.learning", s.mix().learning(), 0, false, 1, false);
  require_range("scenario.mix.static_agents", s.mix().static_agents(), 0, false, 1, false);
  if (s.mix().noncooperative() + s.mix().learning() + s.mix().static_agents() <= 0) {
    throw UsageError("scenario.mix: the three probabilities are all 0");
  }

  const auto& w = c.world();
  require_range("world.dt_s", w.dt_s(), 0, true, kInf, true);
  require_range("world.max_time_ratio", w.max_time_ratio(), 0, true, kInf, true);
  require_range("world.omega_c", w.omega_c(), 0, false, kInf, true);

  require_steps_ordered("curriculum", c.curriculum());
  for (int i = 0; i < c.curriculum_size(); ++i) {
    const int n = c.curriculum(i).max_agents();
    if (n < s.min_agents()) {
      throw UsageError("curriculum[" + std::to_string(i) + "].max_agents = " + std::to_string(n) +
                       " must be >= scenario.min_agents = " + std::to_string(s.min_agents()));
    }
  }
  require_at_least("updates", c.updates(), 0);
  require_at_least("checkpoint_every", c.checkpoint_every(), 0);
  require_positive("threads", c.threads());
  require_at_least("eval_episodes", c.eval_episodes(), 0);
  if (c.eval_episodes() > 0) require_positive("eval_every", c.eval_every());
}

std::string to_text(const TrainConfig& cfg) {
  std::string out;
  print_message(cfg, 0, out);
  return out;
}

snn::ActorConfig actor_config(const TrainConfig& cfg) {
  const auto& a = cfg.actor();
  snn::ActorConfig c;
  c.emb = a.emb();
  c.heads = a.heads();
  c.head_dim = a.head_dim();
  c.mlp_hidden = a.mlp_hidden();
  c.atf = a.atf();
  c.host_hidden = a.host_hidden();
  c.fc2 = a.fc2();
  c.T = a.time_steps();
  c.freeze_spike_mlp = a.freeze_spike_mlp();
  c.gate_bias = a.gate_bias();
  return c;
}

snn::CriticConfig critic_config(const TrainConfig& cfg) {
  const auto& k = cfg.critic();
  snn::CriticConfig c;
  c.emb = k.emb();
  c.heads = k.heads();
  c.head_dim = k.head_dim();
  c.mlp_hidden = k.mlp_hidden();
  c.fc1 = k.fc1();
  c.fc2 = k.fc2();
  return c;
}

sim::ScenarioConfig scenario_config(const TrainConfig& cfg, int max_agents) {
  const auto& s = cfg.scenario();
  sim::ScenarioConfig c;
  c.family = sim::parse_family(s.family());
  c.p_swap = s.p_swap();
  c.p_circle = s.p_circle();
  c.min_agents = s.min_agents();
  c.max_agents = max_agents;
  c.min_speed_mps = s.min_speed_mps();
  c.max_speed_mps = s.max_speed_mps();
  c.min_radius_m = s.min_radius_m();
  c.max_radius_m = s.max_radius_m();
  c.random_heading = s.random_heading();
  c.mix.noncooperative = s.mix().noncooperative();
  c.mix.learning = s.mix().learning();
  c.mix.static_ = s.mix().static_agents();
  return c;
}

sim::WorldConfig world_config(const TrainConfig& cfg) {
  sim::WorldConfig c;
  c.dt_s = cfg.world().dt_s();
  c.max_time_ratio = cfg.world().max_time_ratio();
  c.omega_c = cfg.world().omega_c();
  c.end_when_all_agents_done = false;  // training: game over once every learning agent is done
  return c;
}

double schedule_at(const pb::RepeatedPtrField<ScheduleStep>& steps, std::int64_t update) {
  if (steps.empty()) throw UsageError("empty schedule");
  double v = steps[0].value();
  for (const auto& s : steps) {
    if (s.from_update() > update) break;
    v = s.value();
  }
  return v;
}

int max_agents_at(const TrainConfig& cfg, std::int64_t update) {
  if (cfg.curriculum().empty()) throw UsageError("empty curriculum");
  int n = cfg.curriculum(0).max_agents();
  for (const auto& s : cfg.curriculum()) {
    if (s.from_update() > update) break;
    n = s.max_agents();
  }
  return n;
}

std::uint64_t config_hash(const TrainConfig& cfg) {
  TrainConfig c = cfg;
  c.clear_preset();
  c.clear_updates();
  c.clear_checkpoint_every();
  c.clear_threads();
  c.clear_eval_episodes();
  c.clear_eval_every();
  std::string bytes;
  {
    pb::io::StringOutputStream sos(&bytes);
    pb::io::CodedOutputStream cos(&sos);
    cos.SetSerializationDeterministic(true);
    c.SerializeToCodedStream(&cos);
  }
  return snn::fnv1a64(bytes.data(), bytes.size());
}

std::string hash_string(std::uint64_t hash) {
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(hash));
  return buf;
}

}  // namespace casrl::config
