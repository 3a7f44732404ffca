// The codec's shared parts (not installed): the encoder's version stamp and the decoder's checks, which throw
// `Rejected` inside a decoder and never out of `decode` (codec.cpp: the per-type decoders; codec_encode.cpp: the
// encoders; codec_external.cpp: the 3.3 velocity messages).
#pragma once

#include <flatbuffers/flatbuffers.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm_generated.h"

namespace jetswarm::bus::codec {

namespace w = jetswarm::wire;

// ---- encoding -----------------------------------------------------------------------------------

inline const w::ProtocolVersion kVersion(kProtocolMajor, kProtocolMinor);

inline Buffer finish(flatbuffers::FlatBufferBuilder& fbb) {
  return Buffer(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize());
}

inline w::RobotPose to_wire(const RobotPose& p) {
  return w::RobotPose(p.x_m, p.y_m, p.heading_rad, p.quality, p.id, p.lost);
}

// ---- validation ---------------------------------------------------------------------------------

// Internal only: thrown by the checks below and caught in decode(), so no exception leaves the codec.
struct Rejected {
  DecodeError error;
};

/// A field's path, built into a string only when a check fails.
struct Field {
  std::string_view name;
  std::string_view list = {};
  std::size_t index = 0;
  std::string_view outer = {};  // for nested lists: "followers[1].l_m[0]"
  std::size_t outer_index = 0;

  std::string str() const {
    std::string s;
    if (!outer.empty()) s += std::string(outer) + "[" + std::to_string(outer_index) + "].";
    if (!list.empty()) s += std::string(list) + "[" + std::to_string(index) + "]";
    if (!list.empty() && !name.empty()) s += ".";
    s += name;
    return s;
  }
};

[[noreturn]] inline void reject(RejectReason reason, const Field& f, std::string detail) {
  throw Rejected{DecodeError{reason, f.str(), std::move(detail)}};
}

inline std::uint16_t checked_camera(std::uint16_t id) {
  if (id >= kMaxCameras)
    reject(RejectReason::out_of_range, {"camera_id"},
           std::to_string(id) + " not in [0, " + std::to_string(kMaxCameras - 1) + "]");
  return id;
}

inline std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

inline double finite(double v, const Field& f) {
  if (!std::isfinite(v)) reject(RejectReason::not_finite, f, num(v));
  return v;
}

[[noreturn, gnu::cold, gnu::noinline]] inline void reject_range(double v, double lo, double hi, const Field& f) {
  finite(v, f);
  reject(RejectReason::out_of_range, f, num(v) + " not in [" + num(lo) + ", " + num(hi) + "]");
}

// Inline with the check first: every entry of every `poses` a robot reads passes four (PERFORMANCE.md).
// A value within finite bounds is finite; anything else is refused as before (not finite, then out of range).
inline double in_range(double v, double lo, double hi, const Field& f) {
  if (v >= lo && v <= hi) [[likely]]
    return v;
  reject_range(v, lo, hi, f);
}

inline double positive(double v, double hi, const Field& f) {
  finite(v, f);
  if (!(v > 0.0) || v > hi) reject(RejectReason::out_of_range, f, num(v) + " not in (0, " + num(hi) + "]");
  return v;
}

inline double stamp(double v, const Field& f) { return in_range(v, 0.0, 1e12, f); }
inline double coordinate(double v, const Field& f) { return in_range(v, -kMaxCoordinate_m, kMaxCoordinate_m, f); }
// Headings may arrive unwrapped by at most one turn; decoding wraps them.
inline double heading(double v, const Field& f) { return wrap_angle(in_range(v, -2.0 * kPi, 2.0 * kPi, f)); }
inline double speed(double v, const Field& f) { return in_range(v, -kMaxSpeed_mps, kMaxSpeed_mps, f); }

template <class V>
std::size_t count(const V* v, std::size_t max, const Field& f) {
  const std::size_t n = v ? v->size() : 0;
  if (n > max) reject(RejectReason::out_of_range, f, std::to_string(n) + " elements, at most " + std::to_string(max));
  return n;
}

inline std::string text(const flatbuffers::String* s, const Field& f) {
  if (!s) return {};
  if (s->size() > kMaxStringLength)
    reject(RejectReason::out_of_range, f,
           std::to_string(s->size()) + " bytes, at most " + std::to_string(kMaxStringLength));
  return s->str();
}

template <class E>
E enum_value(int raw, int max, const Field& f) {
  if (raw < 0 || raw > max) reject(RejectReason::out_of_range, f, "unknown enum value " + std::to_string(raw));
  return static_cast<E>(raw);
}

template <class Table>
const Table* verified_root(Bytes payload, std::vector<std::uint64_t>& aligned) {
  if (payload.size() < 8)  // root offset + vtable offset: nothing shorter can be a table
    reject(RejectReason::corrupt, Field{""}, "payload of " + std::to_string(payload.size()) + " bytes is truncated");
  const std::uint8_t* data = payload.data();
  // FlatBuffers reads scalars in place; a ZeroMQ frame may sit at any address (small frames live
  // inside zmq_msg_t), so copy to 8-byte aligned storage when needed.
  if (reinterpret_cast<std::uintptr_t>(data) % alignof(std::uint64_t) != 0) {
    aligned.resize((payload.size() + 7) / 8);
    std::memcpy(aligned.data(), payload.data(), payload.size());
    data = reinterpret_cast<const std::uint8_t*>(aligned.data());
  }
  flatbuffers::Verifier verifier(data, payload.size(), /*max_depth=*/16, /*max_tables=*/100000);
  if (!verifier.VerifyBuffer<Table>(nullptr))
    reject(RejectReason::corrupt, Field{""},
           "flatbuffers verifier failed (truncated, corrupt or missing required field)");
  const Table* t = flatbuffers::GetRoot<Table>(data);
  const auto major = t->protocol()->major_version();
  if (major < kOldestReadableMajor || major > kProtocolMajor)
    reject(RejectReason::wrong_major_version, Field{"protocol.major_version"},
           std::to_string(major) + ", this reader speaks " + std::to_string(kOldestReadableMajor) + ".x to " +
               std::to_string(kProtocolMajor) + ".x");
  return t;
}

/// A group name field (absent = "", the default group); 1.x messages have none.
inline std::string group_name(const flatbuffers::String* s, const Field& f) {
  std::string g = text(s, f);
  if (auto why = refuse_group_name(g)) reject(RejectReason::out_of_range, f, *why);
  return g;
}

// The verifier checks a vector of structs for bounds but not for the structs' own alignment, so
// a crafted buffer can place 8-byte fields at 4-byte boundaries: copy each element out instead
// of reading it in place (found by fuzz_decode).
template <class S>
S element(const flatbuffers::Vector<const S*>* v, std::size_t i) {
  S s;
  std::memcpy(static_cast<void*>(&s), v->Data() + i * sizeof(S), sizeof(S));
  return s;
}

/// The same for a vector of doubles (fuzz_decode found an l_m vector at a 4-byte boundary).
inline double element(const flatbuffers::Vector<double>* v, std::size_t i) {
  double d;
  std::memcpy(&d, v->Data() + i * sizeof(double), sizeof d);
  return flatbuffers::EndianScalar(d);
}

/// A list of engage ids (3.0): each non-zero, at most `max`, read element by element (alignment, as above).
inline std::vector<EngageId> engage_ids(const flatbuffers::Vector<std::uint64_t>* v, std::size_t max,
                                        std::string_view name) {
  const std::size_t n = count(v, max, Field{name});
  std::vector<EngageId> ids(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t id;
    std::memcpy(&id, v->Data() + i * sizeof id, sizeof id);
    ids[i] = flatbuffers::EndianScalar(id);
    if (ids[i] == 0) reject(RejectReason::out_of_range, {"", name, i}, "engage id 0 (ids are non-zero)");
  }
  return ids;
}

[[gnu::always_inline]] inline RobotPose robot_pose(const w::RobotPose& p, std::string_view list, std::size_t i) {
  RobotPose r;
  r.id = p.id();
  r.x_m = coordinate(p.x_m(), {"x_m", list, i});
  r.y_m = coordinate(p.y_m(), {"y_m", list, i});
  r.heading_rad = heading(p.heading_rad(), {"heading_rad", list, i});
  r.quality = in_range(p.quality(), 0.0, 1.0, {"quality", list, i});
  r.lost = p.lost();
  return r;
}

// ---- per-type decoders --------------------------------------------------------------------------

/// Specialised per message type (codec.cpp, codec_external.cpp); `run` throws Rejected.
template <class T>
struct Decoder;

}  // namespace jetswarm::bus::codec

namespace jetswarm::bus {

template <class T>
Decoded<T> decode(Bytes payload) {
  std::vector<std::uint64_t> aligned;
  try {
    return codec::Decoder<T>::run(payload, aligned);
  } catch (const codec::Rejected& r) {
    return Decoded<T>::failure(r.error);
  }
}

}  // namespace jetswarm::bus
