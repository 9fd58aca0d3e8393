// poisson_mesh: screened Poisson mesh of an oriented point PLY (e.g. the surfel model).
//   poisson_mesh POINTS.ply OUT.ply [--depth D] [--trim M] [--point-weight W]
//                [--box XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX]
// POINTS.ply needs vertex normals (nx ny nz); --box meshes only the points inside it. Prints
// the vertex and triangle counts.
#include <iostream>
#include <string>

#include "active_mvs/common/parse.h"
#include "active_mvs/common/ply.h"
#include "active_mvs/eval/poisson_mesher.h"

int main(int argc, char** argv) {
  namespace am = active_mvs;
  if (argc < 3) {
    std::cerr << "usage: poisson_mesh POINTS.ply OUT.ply [--depth D] [--trim M] "
                 "[--point-weight W] [--box XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX]\n";
    return 2;
  }
  am::eval::PoissonMesher::Config config;
  for (int i = 3; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--box") {
      std::vector<double> b;
      if (!am::common::parseDoubleList(argv[i + 1], &b) || b.size() != 6 || b[0] >= b[3] ||
          b[1] >= b[4] || b[2] >= b[5]) {
        std::cerr << "poisson_mesh: --box needs XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX with each min "
                     "below its max, got '"
                  << argv[i + 1] << "'\n";
        return 2;
      }
      config.crop =
          Eigen::AlignedBox3f(Eigen::Vector3f(b[0], b[1], b[2]), Eigen::Vector3f(b[3], b[4], b[5]));
      continue;
    }
    double v = 0.0;
    if (!am::common::parseDouble(argv[i + 1], &v)) {
      std::cerr << "poisson_mesh: " << a << " needs a number, got '" << argv[i + 1] << "'\n";
      return 2;
    }
    if (a == "--depth") {
      config.depth = static_cast<int>(v);
    } else if (a == "--trim") {
      config.trim_distance_m = v;
    } else if (a == "--point-weight") {
      config.point_weight = static_cast<float>(v);
    } else {
      std::cerr << "poisson_mesh: unknown option '" << a << "'\n";
      return 2;
    }
  }
  am::common::PlyData points, mesh;
  std::string why;
  if (!am::common::readPly(argv[1], &points, &why)) {
    std::cerr << "poisson_mesh: " << why << "\n";
    return 1;
  }
  if (points.normals.empty()) {
    std::cerr << "poisson_mesh: " << argv[1] << " has no vertex normals (nx ny nz)\n";
    return 1;
  }
  if (!am::eval::PoissonMesher(config).mesh(points.positions, points.normals, &mesh, &why) ||
      !am::common::writePly(argv[2], mesh, &why)) {
    std::cerr << "poisson_mesh: " << why << "\n";
    return 1;
  }
  std::cout << "poisson_mesh: " << mesh.positions.size() << " vertices, " << mesh.triangles.size()
            << " triangles -> " << argv[2] << "\n";
  return 0;
}
