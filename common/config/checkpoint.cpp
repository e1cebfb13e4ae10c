#include "config/checkpoint.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <map>
#include <sstream>

#include "config/config.h"
#include "core/error.h"
#include "core/fs.h"

namespace casrl::config {

namespace pb = google::protobuf;

namespace {

constexpr std::size_t kHeaderBytes = 8 + 4 + 8;  // magic, envelope version, payload length
constexpr std::size_t kTrailerBytes = 8;         // checksum

template <class T>
void put_le(std::string& out, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

template <class T>
T get_le(const std::string& in, std::size_t pos) {
  T v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) {
    v |= static_cast<T>(static_cast<unsigned char>(in[pos + i])) << (8 * i);
  }
  return v;
}

std::string shape_of(const TensorBlob& b) {
  return snn::shape_string(std::vector<int>(b.shape().begin(), b.shape().end()));
}

std::int64_t shape_scalars(const pb::RepeatedField<std::int32_t>& shape) {
  std::int64_t n = 1;
  for (const auto d : shape) n *= d;
  return n;
}

std::string fmt_time(std::int64_t unix_s) {
  if (unix_s <= 0) return "unknown";
  const std::time_t t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return buf;
}

}  // namespace

std::string encode_checkpoint(const Checkpoint& ckp) {
  Checkpoint c = ckp;
  if (c.schema_version() == 0) c.set_schema_version(kCheckpointSchemaVersion);
  std::string payload;
  bool ok = false;
  {
    pb::io::StringOutputStream sos(&payload);
    pb::io::CodedOutputStream cos(&sos);
    cos.SetSerializationDeterministic(true);  // same state -> same bytes
    ok = c.SerializeToCodedStream(&cos);
  }
  if (!ok) throw OutputError("cannot serialize checkpoint (" + std::to_string(c.ByteSizeLong()) + " bytes)");
  std::string out;
  out.reserve(kHeaderBytes + payload.size() + kTrailerBytes);
  out.append(kCheckpointMagic, sizeof kCheckpointMagic);
  put_le<std::uint32_t>(out, kCheckpointEnvelopeVersion);
  put_le<std::uint64_t>(out, payload.size());
  out += payload;
  put_le<std::uint64_t>(out, snn::fnv1a64(payload.data(), payload.size()));
  return out;
}

Checkpoint decode_checkpoint(const std::string& bytes, const std::string& what) {
  const std::string pre = "checkpoint " + what + ": ";
  const std::size_t n = bytes.size();
  const std::size_t magic_n = std::min(n, sizeof kCheckpointMagic);
  if (std::memcmp(bytes.data(), kCheckpointMagic, magic_n) != 0) {
    throw InputError(pre + "bad magic (not a casrl checkpoint; expected it to start with \"CASRLCKP\")");
  }
  if (n < kHeaderBytes + kTrailerBytes) {
    throw InputError(pre + "truncated: expected at least " + std::to_string(kHeaderBytes + kTrailerBytes) +
                     " bytes, found " + std::to_string(n));
  }
  const auto version = get_le<std::uint32_t>(bytes, 8);
  if (version != kCheckpointEnvelopeVersion) {
    throw InputError(pre + "envelope version " + std::to_string(version) + " is not supported (this build reads " +
                     std::to_string(kCheckpointEnvelopeVersion) + ")");
  }
  const auto len = get_le<std::uint64_t>(bytes, 12);
  const std::uint64_t available = n - kHeaderBytes - kTrailerBytes;
  if (len > available) {
    // Compare in u64 so a corrupted length cannot overflow.
    const std::uint64_t expected = len > UINT64_MAX - kHeaderBytes - kTrailerBytes ? UINT64_MAX
                                                                                  : len + kHeaderBytes + kTrailerBytes;
    throw InputError(pre + "truncated: expected " + std::to_string(expected) + " bytes, found " + std::to_string(n));
  }
  if (len < available) {
    throw InputError(pre + std::to_string(available - len) + " unexpected bytes after the checksum (expected " +
                     std::to_string(len + kHeaderBytes + kTrailerBytes) + " bytes, found " + std::to_string(n) + ")");
  }
  const char* payload = bytes.data() + kHeaderBytes;
  const auto stored = get_le<std::uint64_t>(bytes, kHeaderBytes + len);
  const auto actual = snn::fnv1a64(payload, len);
  if (stored != actual) {
    throw InputError(pre + "checksum mismatch (stored " + hash_string(stored) + ", computed " + hash_string(actual) +
                     "): the file is corrupted");
  }
  Checkpoint c;
  if (len > static_cast<std::uint64_t>(INT32_MAX) || !c.ParseFromArray(payload, static_cast<int>(len))) {
    throw InputError(pre + "payload does not parse as a Checkpoint message");
  }
  if (c.schema_version() == 0) throw InputError(pre + "schema_version is missing");
  if (c.schema_version() > kCheckpointSchemaVersion) {
    throw InputError(pre + "schema version " + std::to_string(c.schema_version()) +
                     " is newer than this build supports (" + std::to_string(kCheckpointSchemaVersion) +
                     "); use a newer casrl");
  }
  if (c.schema_version() < 2 && c.has_config()) {
    // Schema 1 wrote one coefficient, and proto3 does not store a 0: absent means 0.
    PpoConfig* p = c.mutable_config()->mutable_ppo();
    if (!p->has_entropy_coef() && p->entropy_size() == 0) p->set_entropy_coef(0.0);
    fold_entropy_coef(*c.mutable_config());
  }
  return c;
}

void write_checkpoint(const std::filesystem::path& path, const Checkpoint& ckp) {
  write_file_atomic(path, encode_checkpoint(ckp));
}

Checkpoint read_checkpoint(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw InputError("checkpoint " + path.string() + ": no such file");
  if (std::filesystem::is_directory(path, ec)) throw InputError("checkpoint " + path.string() + ": is a folder");
  return decode_checkpoint(read_file(path), path.string());
}

void fill_blob(TensorBlob& blob, const std::string& name, const std::vector<int>& shape,
               std::span<const float> values) {
  blob.Clear();
  blob.set_name(name);
  for (const int d : shape) blob.add_shape(d);
  std::string* data = blob.mutable_data();
  data->resize(values.size() * 4);
  char* p = data->data();
  for (const float v : values) {
    const auto bits = std::bit_cast<std::uint32_t>(v);
    for (int i = 0; i < 4; ++i) *p++ = static_cast<char>((bits >> (8 * i)) & 0xff);
  }
}

std::vector<float> blob_values(const TensorBlob& blob, const std::string& what) {
  const std::int64_t n = shape_scalars(blob.shape());
  if (n < 0 || static_cast<std::uint64_t>(blob.data().size()) != static_cast<std::uint64_t>(n) * 4) {
    throw InputError(what + ": tensor '" + blob.name() + "' " + shape_of(blob) + " holds " +
                     std::to_string(blob.data().size()) + " bytes, expected " + std::to_string(n * 4));
  }
  std::vector<float> out(static_cast<std::size_t>(n));
  const auto* p = reinterpret_cast<const unsigned char*>(blob.data().data());
  for (auto& v : out) {
    std::uint32_t bits = 0;
    for (int i = 0; i < 4; ++i) bits |= static_cast<std::uint32_t>(*p++) << (8 * i);
    v = std::bit_cast<float>(bits);
  }
  return out;
}

void pack_params(const snn::ParamSet<float>& params, pb::RepeatedPtrField<TensorBlob>* out) {
  out->Clear();
  for (const auto& p : params.all()) fill_blob(*out->Add(), p.name, p.shape, p.value);
}

void unpack_params(const pb::RepeatedPtrField<TensorBlob>& blobs, snn::ParamSet<float>& params,
                   const std::string& what) {
  std::map<std::string, const TensorBlob*> by_name;
  for (const auto& b : blobs) {
    if (!by_name.emplace(b.name(), &b).second) throw InputError(what + ": tensor '" + b.name() + "' appears twice");
  }
  // Check everything before touching `params`.
  std::vector<std::vector<float>> values;
  values.reserve(params.size());
  for (const auto& p : params.all()) {
    const auto it = by_name.find(p.name);
    if (it == by_name.end()) {
      throw InputError(what + ": tensor '" + p.name + "' " + snn::shape_string(p.shape) + " is missing");
    }
    const TensorBlob& b = *it->second;
    if (!std::equal(p.shape.begin(), p.shape.end(), b.shape().begin(), b.shape().end())) {
      throw InputError(what + ": tensor '" + p.name + "' has shape " + shape_of(b) + ", expected " +
                       snn::shape_string(p.shape));
    }
    values.push_back(blob_values(b, what));
    by_name.erase(it);
  }
  if (!by_name.empty()) {
    const auto& extra = *by_name.begin()->second;
    throw InputError(what + ": unexpected tensor '" + extra.name() + "' " + shape_of(extra) + " (" +
                     std::to_string(by_name.size()) + " extra tensor(s); the network has " +
                     std::to_string(params.size()) + ")");
  }
  for (std::size_t i = 0; i < params.size(); ++i) params[i].value = std::move(values[i]);
}

std::int64_t blob_scalars(const pb::RepeatedPtrField<TensorBlob>& blobs) {
  std::int64_t n = 0;
  for (const auto& b : blobs) n += shape_scalars(b.shape());
  return n;
}

namespace {

// Sums `blobs` into `sum` (sized on the first call), checking they match `ref` (names[0]'s tensors).
void accumulate_blobs(const pb::RepeatedPtrField<TensorBlob>& ref, const pb::RepeatedPtrField<TensorBlob>& blobs,
                      const std::string& net, const std::string& what, std::vector<std::vector<double>>& sum) {
  if (blobs.size() != ref.size()) {
    throw InputError(what + ": " + std::to_string(blobs.size()) + " " + net + " tensors, the first checkpoint has " +
                     std::to_string(ref.size()));
  }
  sum.resize(static_cast<std::size_t>(ref.size()));
  for (int i = 0; i < ref.size(); ++i) {
    const TensorBlob& b = blobs[i];
    if (b.name() != ref[i].name() || !std::equal(b.shape().begin(), b.shape().end(), ref[i].shape().begin(),
                                                 ref[i].shape().end())) {
      throw InputError(what + ": " + net + " tensor " + std::to_string(i) + " is '" + b.name() + "' " + shape_of(b) +
                       ", the first checkpoint has '" + ref[i].name() + "' " + shape_of(ref[i]));
    }
    const std::vector<float> v = blob_values(b, what);
    auto& acc = sum[static_cast<std::size_t>(i)];
    acc.resize(v.size(), 0.0);
    for (std::size_t k = 0; k < v.size(); ++k) {
      if (!std::isfinite(v[k])) {
        throw InputError(what + ": " + net + " tensor '" + b.name() + "' holds a non-finite value at " +
                         std::to_string(k));
      }
      acc[k] += static_cast<double>(v[k]);
    }
  }
}

void store_mean(const std::vector<std::vector<double>>& sum, std::size_t count, pb::RepeatedPtrField<TensorBlob>* out) {
  for (int i = 0; i < out->size(); ++i) {
    TensorBlob& b = (*out)[i];
    const auto& acc = sum[static_cast<std::size_t>(i)];
    std::vector<float> mean(acc.size());
    for (std::size_t k = 0; k < acc.size(); ++k) mean[k] = static_cast<float>(acc[k] / static_cast<double>(count));
    const std::vector<int> shape(b.shape().begin(), b.shape().end());
    const std::string name = b.name();  // fill_blob clears the blob first
    fill_blob(b, name, shape, mean);
  }
}

}  // namespace

Checkpoint average_weights(const std::vector<Checkpoint>& cks, const std::vector<std::string>& names) {
  if (cks.empty()) throw UsageError("average_weights: no checkpoints");
  if (names.size() != cks.size()) throw UsageError("average_weights: one name per checkpoint");
  std::size_t newest = 0;
  for (std::size_t i = 1; i < cks.size(); ++i) {
    if (cks[i].update() > cks[newest].update()) newest = i;
  }
  std::vector<std::vector<double>> actor_sum, critic_sum;
  for (std::size_t i = 0; i < cks.size(); ++i) {
    accumulate_blobs(cks[0].actor(), cks[i].actor(), "actor", names[i], actor_sum);
    accumulate_blobs(cks[0].critic(), cks[i].critic(), "critic", names[i], critic_sum);
  }
  Checkpoint out = cks[newest];
  store_mean(actor_sum, cks.size(), out.mutable_actor());
  store_mean(critic_sum, cks.size(), out.mutable_critic());
  out.set_created_unix_s(static_cast<std::int64_t>(std::time(nullptr)));
  return out;
}

std::string describe(const Checkpoint& ckp) {
  const auto& c = ckp.config();
  std::ostringstream o;
  const auto& a = c.actor();
  const auto& k = c.critic();
  o << "schema version   " << ckp.schema_version() << "\n";
  o << "preset           " << (c.preset().empty() ? "-" : c.preset()) << "\n";
  // The label is the --preset of the command line; overrides may have turned it into another preset's method.
  const std::string same = preset_with_method(c);
  o << "method           "
    << (same.empty() ? "no preset's (overrides: see the configuration)" : "exactly preset " + same + "'s (seed aside)")
    << "\n";
  o << "actor            " << a.encoder() << "  E" << a.emb() << " H" << a.heads() << " Dh" << a.head_dim() << " M"
    << a.mlp_hidden() << " A" << a.atf() << " O" << a.host_hidden() << " F" << a.fc2() << " T" << a.time_steps()
    << (a.freeze_spike_mlp() ? "  (SpikeMLP frozen)" : "") << "\n";
  o << "critic           " << k.kind() << "  E" << k.emb() << " H" << k.heads() << " Dh" << k.head_dim() << " M"
    << k.mlp_hidden() << " fc1 " << k.fc1() << " fc2 " << k.fc2() << "\n";
  o << "update           " << ckp.update();
  if (c.updates() > 0) o << " of " << c.updates();
  o << "\n";
  o << "parameters       actor " << blob_scalars(ckp.actor()) << " in " << ckp.actor_size() << " tensors, critic "
    << blob_scalars(ckp.critic()) << " in " << ckp.critic_size() << " tensors\n";
  o << "adam             step " << ckp.adam().step() << ", " << ckp.adam().m_size() << " moment tensors\n";
  o << "streams          ";
  if (ckp.streams().empty()) o << "-";
  for (int i = 0; i < ckp.streams_size(); ++i) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(ckp.streams(i).state()));
    o << (i ? ", " : "") << ckp.streams(i).name() << "=" << buf;
  }
  o << "\n";
  const auto& s = ckp.stats();
  o << "stats            " << s.samples() << " samples, " << s.episodes() << " episodes (goal " << s.goals()
    << ", collision " << s.collisions() << ", timeout " << s.timeouts() << "), ";
  char wall[32];
  std::snprintf(wall, sizeof wall, "%.1f", s.wall_time_s());
  o << wall << " s wall time\n";
  o << "rollout state    " << ckp.rollout_state().size() << " bytes\n";
  o << "config hash      " << hash_string(config_hash(c)) << "\n";
  o << "created          " << fmt_time(ckp.created_unix_s()) << "\n";
  return o.str();
}

}  // namespace casrl::config
