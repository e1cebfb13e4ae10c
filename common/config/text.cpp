// Protobuf text format: parsing (first error with its position), merging a file on a preset, composing
// preset + file + overrides, and the printer (every field, defaults included).
#include "config/config.h"

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "config/config_internal.h"
#include "core/error.h"
#include "core/fs.h"

namespace casrl::config {

namespace pb = google::protobuf;
using detail::num;

namespace {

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
    // An `optional` scalar prints only when set (ppo.entropy_coef, which every layer folds away).
    if (!is_msg && f->has_presence() && !r->HasField(m, f)) continue;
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

namespace detail {

std::string join(const std::vector<std::string>& v, const char* sep) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) out += (i ? sep : "") + v[i];
  return out;
}

void parse_into(pb::Message& msg, const std::string& text, const std::string& source, bool merge) {
  FirstErrorCollector errors(source);
  pb::TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  const bool ok = merge ? parser.MergeFromString(text, &msg) : parser.ParseFromString(text, &msg);
  if (!ok) throw UsageError(errors.message().empty() ? source + ": cannot parse configuration" : errors.message());
}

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

}  // namespace detail

using detail::parse_into;

TrainConfig parse_text(const std::string& text, const std::string& source) {
  TrainConfig c;
  parse_into(c, text, source, /*merge=*/false);
  if (c.ppo().has_entropy_coef() && c.ppo().entropy_size() > 0) {
    throw UsageError(source + ": sets both ppo.entropy_coef and ppo.entropy; keep one (entropy_coef: X is entropy "
                     "{ from_update: 0 value: X })");
  }
  fold_entropy_coef(c);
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
  fold_entropy_coef(merged);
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

std::string to_text(const TrainConfig& cfg) {
  std::string out;
  print_message(cfg, 0, out);
  return out;
}

}  // namespace casrl::config
