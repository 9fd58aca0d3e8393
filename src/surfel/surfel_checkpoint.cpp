// SurfelMap::writeCheckpoint / readCheckpoint (issue 15: a respawned surfel_node goes on from
// its last checkpoint). Layout, little endian as the machine writes it:
//   "AMVSSURF" | u32 version | u32 bytes a surfel | u32 fused depth maps
//   | u64 keyframes, each: u32 id, 16 doubles (the 4x4 pose, column major)
//   | u64 surfels, each: u32 anchor keyframe id, then the Surfel's fields in declaration
//     order (6 floats, 3 bytes, 2 floats, 5 u32, 2 doubles: kSurfelBytes)
#include <cstring>
#include <fstream>
#include <ostream>

#include "active_mvs/common/atomic_file.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/surfel/surfel_map.h"

namespace active_mvs {
namespace surfel {

namespace {

constexpr char kMagic[8] = {'A', 'M', 'V', 'S', 'S', 'U', 'R', 'F'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint32_t kSurfelBytes = 6 * 4 + 3 + 2 * 4 + 5 * 4 + 2 * 8;

template <typename T>
void put(std::ostream& out, const T& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof(T));
}

template <typename T>
bool get(std::istream& in, T* v) {
  return static_cast<bool>(in.read(reinterpret_cast<char*>(v), sizeof(T)));
}

void putSurfel(std::ostream& out, const Surfel& s) {
  out.write(reinterpret_cast<const char*>(s.p_W.data()), 3 * sizeof(float));
  out.write(reinterpret_cast<const char*>(s.n_W.data()), 3 * sizeof(float));
  out.write(reinterpret_cast<const char*>(s.rgb.data()), 3);
  put(out, s.weight);
  put(out, s.radius_m);
  put(out, s.created_keyframe);
  put(out, s.last_fused_keyframe);
  put(out, s.anchor_keyframe);
  put(out, s.fused_count);
  put(out, s.last_fused_frame);
  put(out, s.created_stamp_s);
  put(out, s.last_fused_stamp_s);
}

bool getSurfel(std::istream& in, Surfel* s) {
  in.read(reinterpret_cast<char*>(s->p_W.data()), 3 * sizeof(float));
  in.read(reinterpret_cast<char*>(s->n_W.data()), 3 * sizeof(float));
  in.read(reinterpret_cast<char*>(s->rgb.data()), 3);
  return get(in, &s->weight) && get(in, &s->radius_m) && get(in, &s->created_keyframe) &&
         get(in, &s->last_fused_keyframe) && get(in, &s->anchor_keyframe) &&
         get(in, &s->fused_count) && get(in, &s->last_fused_frame) &&
         get(in, &s->created_stamp_s) && get(in, &s->last_fused_stamp_s);
}

}  // namespace

bool SurfelMap::writeCheckpoint(const std::string& path, std::string* why) const {
  return common::writeFileAtomically(
      path,
      [&](std::ostream& out, std::string*) {
        out.write(kMagic, sizeof kMagic);
        put(out, kVersion);
        put(out, kSurfelBytes);
        put(out, frame_);
        put(out, static_cast<std::uint64_t>(keyframes_.size()));
        for (const KeyframeSlot& k : keyframes_) {
          put(out, k.id);
          const Eigen::Matrix4d m = k.T_W_C.matrix();
          out.write(reinterpret_cast<const char*>(m.data()), 16 * sizeof(double));
        }
        put(out, static_cast<std::uint64_t>(live_));
        for (std::size_t i = 0; i < storage_.size(); ++i) {
          if (!alive_[i]) continue;
          put(out, keyframes_[anchor_slot_[i]].id);
          putSurfel(out, storage_[i]);
        }
        return static_cast<bool>(out);
      },
      why);
}

bool SurfelMap::readCheckpoint(const std::string& path, std::string* why) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return common::invalid(why, "cannot open the checkpoint " + path);
  char magic[sizeof kMagic];
  std::uint32_t version = 0, surfel_size = 0, frames = 0;
  if (!in.read(magic, sizeof magic) || std::memcmp(magic, kMagic, sizeof kMagic) != 0)
    return common::invalid(why, path + " is not a surfel checkpoint (no AMVSSURF header)");
  if (!get(in, &version) || version != kVersion)
    return common::invalid(why, path + ": checkpoint version " + std::to_string(version) +
                                    ", expected " + std::to_string(kVersion));
  if (!get(in, &surfel_size) || surfel_size != kSurfelBytes)
    return common::invalid(why, path + ": written with another surfel layout (" +
                                    std::to_string(surfel_size) + " bytes a surfel, this build " +
                                    std::to_string(kSurfelBytes) + ")");
  std::uint64_t n_keyframes = 0;
  if (!get(in, &frames) || !get(in, &n_keyframes))
    return common::invalid(why, path + ": truncated in the header");
  std::vector<KeyframeSlot> keyframes;
  std::unordered_map<std::uint32_t, std::uint32_t> slot_of;
  for (std::uint64_t k = 0; k < n_keyframes; ++k) {
    KeyframeSlot slot;
    Eigen::Matrix4d m;
    if (!get(in, &slot.id) || !in.read(reinterpret_cast<char*>(m.data()), 16 * sizeof(double)))
      return common::invalid(why, path + ": truncated in keyframe " + std::to_string(k) + " of " +
                                      std::to_string(n_keyframes));
    slot.T_W_C.matrix() = m;
    slot_of.emplace(slot.id, static_cast<std::uint32_t>(keyframes.size()));
    keyframes.push_back(slot);
  }
  std::uint64_t n_surfels = 0;
  if (!get(in, &n_surfels)) return common::invalid(why, path + ": truncated before the surfels");
  if (n_surfels > config_.max_surfels)
    return common::invalid(why, path + ": " + std::to_string(n_surfels) +
                                    " surfels, more than max_surfels " +
                                    std::to_string(config_.max_surfels));
  std::vector<Surfel> surfels(n_surfels);
  std::vector<std::uint32_t> slots(n_surfels);
  for (std::uint64_t i = 0; i < n_surfels; ++i) {
    std::uint32_t anchor = 0;
    if (!get(in, &anchor) || !getSurfel(in, &surfels[i]))
      return common::invalid(why, path + ": truncated in surfel " + std::to_string(i) + " of " +
                                      std::to_string(n_surfels));
    const auto it = slot_of.find(anchor);
    if (it == slot_of.end())
      return common::invalid(why, path + ": surfel " + std::to_string(i) +
                                      " is anchored to keyframe " + std::to_string(anchor) +
                                      ", which the checkpoint does not hold");
    slots[i] = it->second;
  }
  clear();
  keyframes_ = std::move(keyframes);
  keyframe_slot_ = std::move(slot_of);
  for (std::uint64_t i = 0; i < n_surfels; ++i) addSurfel(surfels[i], slots[i]);
  frame_ = frames;
  return true;
}

}  // namespace surfel
}  // namespace active_mvs
