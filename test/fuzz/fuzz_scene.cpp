// libFuzzer target for the scene loading paths (scripts/fuzz_scene builds and runs it).
// Input: one mode byte, then the payload.
//   'o' 'p' 'd' 's' 'f': a mesh file (OBJ, PLY, COLLADA, STL, OFF) through appendMeshMemory
//   't':                 a TGA texture through internal::decodeTga
//   'P':                 a PLY file through common::parsePly (models, ground truth, surfels)
//   'g':                 a Gazebo model.sdf through internal::appendGazeboSdf (the model
//                        folder: the assimp-testmodels directory, so URIs can name real models)
//   anything else:       scene YAML through parseScene (relative paths resolve in the
//                        assimp-testmodels directory, so seeds can name real models)
// The loaders must return false with a message, never crash, hang or leak.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "active_mvs/common/ply.h"
#include "active_mvs/sim/scene.h"
#include "scene_internal.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace active_mvs::sim;
  if (size < 1) return 0;
  const char mode = static_cast<char>(data[0]);
  const std::uint8_t* payload = data + 1;
  const std::size_t n = size - 1;
  Scene scene;
  std::string why;
  const char* ext = nullptr;
  switch (mode) {
    case 'o':
      ext = "obj";
      break;
    case 'p':
      ext = "ply";
      break;
    case 'd':
      ext = "dae";
      break;
    case 's':
      ext = "stl";
      break;
    case 'f':
      ext = "off";
      break;
    default:
      break;
  }
  if (mode == 'P') {
    active_mvs::common::PlyData ply;
    if (active_mvs::common::parsePly(std::string(reinterpret_cast<const char*>(payload), n),
                                     "fuzz.ply", &ply, &why)) {
      // What parses is consistent: optional arrays per vertex, indices in range.
      const std::size_t v = ply.positions.size();
      if ((!ply.normals.empty() && ply.normals.size() != v) ||
          (!ply.colors_rgb.empty() && ply.colors_rgb.size() != v))
        __builtin_trap();
      for (const auto& [name, values] : ply.vertex_scalars) {
        if (values.size() != v) __builtin_trap();
      }
      for (const auto& t : ply.triangles) {
        if (t[0] >= v || t[1] >= v || t[2] >= v) __builtin_trap();
      }
    } else if (why.empty()) {
      __builtin_trap();  // a refusal must say why
    }
    return 0;
  }
  if (mode == 't') {
    const cv::Mat bgr = internal::decodeTga(std::vector<unsigned char>(payload, payload + n));
    if (!bgr.empty() && bgr.type() != CV_8UC3) __builtin_trap();
    return 0;
  }
  bool ok = false;
  if (mode == 'g') {
    const std::string folder = "/usr/share/assimp/models";
    ok = internal::appendGazeboSdf(std::string(reinterpret_cast<const char*>(payload), n),
                                   folder + "/model.sdf", folder, MeshPlacement(), &scene, &why);
  } else if (ext != nullptr) {
    ok = appendMeshMemory(payload, n, ext, "", MeshPlacement(), &scene, &why);
  } else {
    ok = parseScene(std::string(reinterpret_cast<const char*>(payload), n),
                    "/usr/share/assimp/models", "fuzz.yaml", &scene, &why);
  }
  // Whatever loads must be a valid scene (or, for a bare mesh, valid meshes).
  if (ok) {
    for (const Mesh& m : scene.meshes) {
      if (!m.isValid(&why)) __builtin_trap();
    }
  } else if (why.empty()) {
    __builtin_trap();  // a failure must say why
  }
  return 0;
}
