#include "active_mvs/surfel/ply_io.h"

#include "active_mvs/common/ply.h"

namespace active_mvs {
namespace surfel {

namespace {

// The surfels as common::PlyData (x y z nx ny nz red green blue radius weight).
template <typename ForEach>
common::PlyData toPly(std::size_t count, const ForEach& for_each) {
  common::PlyData d;
  d.comments.push_back("active_mvs surfel model (world frame, metres)");
  d.positions.reserve(count);
  d.normals.reserve(count);
  d.colors_rgb.reserve(count);
  std::vector<float> radius, weight;
  radius.reserve(count);
  weight.reserve(count);
  for_each([&](const Surfel& s) {
    d.positions.push_back(s.p_W);
    d.normals.push_back(s.n_W);
    d.colors_rgb.push_back(s.rgb);
    radius.push_back(s.radius_m);
    weight.push_back(s.weight);
  });
  d.vertex_scalars.emplace_back("radius", std::move(radius));
  d.vertex_scalars.emplace_back("weight", std::move(weight));
  return d;
}

}  // namespace

bool writePly(const std::string& path, const SurfelMap& map, std::string* why) {
  return common::writePly(path, toPly(map.size(), [&map](const auto& f) { map.forEach(f); }), why);
}

bool writePly(const std::string& path, const std::vector<Surfel>& surfels, std::string* why) {
  return common::writePly(path,
                          toPly(surfels.size(),
                                [&surfels](const auto& f) {
                                  for (const Surfel& s : surfels) f(s);
                                }),
                          why);
}

bool readPly(const std::string& path, std::vector<Surfel>* surfels, std::string* why) {
  common::PlyData d;
  if (!common::readPly(path, &d, why)) return false;
  const std::vector<float>* radius = d.scalar("radius");
  const std::vector<float>* weight = d.scalar("weight");
  surfels->assign(d.positions.size(), Surfel());
  for (std::size_t i = 0; i < d.positions.size(); ++i) {
    Surfel& s = (*surfels)[i];
    s.p_W = d.positions[i];
    if (!d.normals.empty()) s.n_W = d.normals[i];
    if (!d.colors_rgb.empty()) s.rgb = d.colors_rgb[i];
    if (radius != nullptr) s.radius_m = (*radius)[i];
    if (weight != nullptr) s.weight = (*weight)[i];
  }
  return true;
}

}  // namespace surfel
}  // namespace active_mvs
