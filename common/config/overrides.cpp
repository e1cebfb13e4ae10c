// Command-line overrides: one "key=value" on a dotted path, applied through protobuf reflection.
#include "config/config.h"

#include <charconv>
#include <cmath>
#include <type_traits>

#include "config/config_internal.h"
#include "core/error.h"

namespace casrl::config {

namespace pb = google::protobuf;
using detail::join;
using detail::parse_into;

namespace {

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

}  // namespace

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
  fold_entropy_coef(work);
  cfg = std::move(work);
}

}  // namespace casrl::config
