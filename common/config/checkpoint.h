#pragma once
// Training checkpoints: a serialized Checkpoint message (casrl.proto) inside a checksummed envelope
//   "CASRLCKP" | u32 envelope version (1) | u64 payload length | payload | u64 FNV-1a 64 of the payload
// (integers little-endian). Writes are atomic; reads verify length, checksum and schema before use.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "config/casrl.pb.h"
#include "snn/params.h"

namespace casrl::config {

// Checkpoint.schema_version this build writes. 2: the entropy coefficient is the schedule ppo.entropy (1 stored the
// single ppo.entropy_coef, which decode_checkpoint folds into it; older builds refuse version 2 rather than read
// the coefficient as 0).
inline constexpr std::uint32_t kCheckpointSchemaVersion = 2;
inline constexpr std::uint32_t kCheckpointEnvelopeVersion = 1;
inline constexpr char kCheckpointMagic[8] = {'C', 'A', 'S', 'R', 'L', 'C', 'K', 'P'};

// Encodes `ckp` (schema_version 0 is written as kCheckpointSchemaVersion) in the envelope.
std::string encode_checkpoint(const Checkpoint& ckp);
// Decodes an envelope; `what` names the source in InputError messages.
Checkpoint decode_checkpoint(const std::string& bytes, const std::string& what);

// Atomic: on any failure throws OutputError and leaves an existing file at `path` untouched.
void write_checkpoint(const std::filesystem::path& path, const Checkpoint& ckp);
// InputError naming the file: missing, truncated, bad magic, checksum mismatch, unparsable payload, newer schema.
Checkpoint read_checkpoint(const std::filesystem::path& path);

// One tensor as a blob (float32 little-endian) and back. blob_values throws InputError naming `what` and the
// tensor when the data size does not match the shape.
void fill_blob(TensorBlob& blob, const std::string& name, const std::vector<int>& shape, std::span<const float> values);
std::vector<float> blob_values(const TensorBlob& blob, const std::string& what);

// Every tensor of `params` in order (name, shape, values).
void pack_params(const snn::ParamSet<float>& params, google::protobuf::RepeatedPtrField<TensorBlob>* out);
// Every tensor of `params` must be present with the same shape and no extra tensors may exist; otherwise InputError
// naming `what`, the tensor and both shapes. Values are copied bit-exactly; nothing is changed on error.
void unpack_params(const google::protobuf::RepeatedPtrField<TensorBlob>& blobs, snn::ParamSet<float>& params,
                   const std::string& what);

// Number of scalars in a list of blobs (product of shapes).
std::int64_t blob_scalars(const google::protobuf::RepeatedPtrField<TensorBlob>& blobs);

// Weight averaging (`casrl ckpt average`): the newest of `cks` (highest update; the first on a tie) with every
// actor and critic tensor replaced by the element-wise mean over all of them, summed in double. Everything else
// (Adam moments, counters, streams, rollout state) is the newest one's. InputError naming names[i] and the tensor
// when the checkpoints' tensors differ in name, order or shape, or a value is not finite; nothing is returned then.
Checkpoint average_weights(const std::vector<Checkpoint>& cks, const std::vector<std::string>& names);

// Human-readable summary (what `casrl ckpt info` prints).
std::string describe(const Checkpoint& ckp);

}  // namespace casrl::config
