/// map_slices MAP.bt OUT.png --min X,Y,Z --max X,Y,Z --z Z1[,Z2...] [--trajectory CSV]
///
/// Horizontal slices of a saved volumetric map (an OctoMap .bt, as `octomap/save` and the
/// missions write it) side by side in one PNG: free white, occupied black, unknown grey,
/// inside the box given; the flown path of a mission's trajectory.csv (t_s,x_m,y_m,z_m) in red
/// on every slice, the poses within 1 m of the slice's height darker. One pixel per leaf (enlarged
/// for small boxes); north (+y) up. For looking at where the map is known and where the planner can
/// fly.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <octomap/OcTree.h>
#include <Eigen/Core>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "active_mvs/common/parse.h"

namespace {

bool parseList(const std::string& text, std::vector<double>* out) {
  return active_mvs::common::parseDoubleList(text, out);
}

int usage(const std::string& why) {
  std::cerr << "map_slices: " << why
            << "\nusage: map_slices MAP.bt OUT.png --min X,Y,Z --max X,Y,Z --z Z1[,Z2...]"
               " [--trajectory trajectory.csv]"
               " [--count-box X0,Y0,Z0,X1,Y1,Z1]\n";
  return 2;
}

std::vector<Eigen::Vector3d> readTrajectory(const std::string& path, std::string* why) {
  std::vector<Eigen::Vector3d> out;
  std::ifstream in(path);
  if (!in) {
    *why = "cannot read " + path;
    return out;
  }
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<double> v;
    if (parseList(line, &v) && v.size() >= 4) out.emplace_back(v[1], v[2], v[3]);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) return usage("a map and an output file are needed");
  const std::string map_path = argv[1], out_path = argv[2];
  std::vector<double> lo, hi, zs;
  std::string trajectory_path;
  std::vector<double> count_box;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return usage(a + " needs a value");
    const std::string v = argv[++i];
    if (a == "--min") {
      if (!parseList(v, &lo) || lo.size() != 3) return usage("--min must be X,Y,Z");
    } else if (a == "--max") {
      if (!parseList(v, &hi) || hi.size() != 3) return usage("--max must be X,Y,Z");
    } else if (a == "--z") {
      if (!parseList(v, &zs)) return usage("--z must be a list of heights");
    } else if (a == "--count-box") {
      if (!parseList(v, &count_box) || count_box.size() != 6)
        return usage("--count-box must be X0,Y0,Z0,X1,Y1,Z1");
    } else if (a == "--trajectory") {
      trajectory_path = v;
    } else {
      return usage("unknown option " + a);
    }
  }
  if (lo.size() != 3 || hi.size() != 3 || zs.empty())
    return usage("--min, --max and --z are needed");
  if (!(lo[0] < hi[0] && lo[1] < hi[1])) return usage("--min must be below --max in x and y");

  octomap::OcTree tree(0.1);
  if (!tree.readBinary(map_path)) {
    std::cerr << "map_slices: cannot read an OctoMap binary tree from " << map_path << "\n";
    return 1;
  }
  std::vector<Eigen::Vector3d> path;
  if (!trajectory_path.empty()) {
    std::string why;
    path = readTrajectory(trajectory_path, &why);
    if (!why.empty()) {
      std::cerr << "map_slices: " << why << "\n";
      return 1;
    }
  }
  const double res = tree.getResolution();
  const int w = static_cast<int>(std::ceil((hi[0] - lo[0]) / res));
  const int h = static_cast<int>(std::ceil((hi[1] - lo[1]) / res));
  const int gap = 8;
  const int title_h = 24;
  // Small boxes are enlarged (nearest neighbour) to at least 320 px per slice.
  const int scale = std::max(1, 320 / std::max(w, 1));
  const int sw = w * scale, sh = h * scale;
  cv::Mat img(sh + title_h, static_cast<int>(zs.size()) * (sw + gap), CV_8UC3,
              cv::Scalar(255, 255, 255));
  for (std::size_t s = 0; s < zs.size(); ++s) {
    const int x0 = static_cast<int>(s) * (sw + gap);
    cv::Mat slice(h, w, CV_8UC3);
    std::size_t counts[3] = {0, 0, 0};
    for (int r = 0; r < h; ++r) {
      for (int c = 0; c < w; ++c) {
        const double x = lo[0] + (c + 0.5) * res, y = hi[1] - (r + 0.5) * res;
        const octomap::OcTreeNode* n = tree.search(x, y, zs[s]);
        cv::Vec3b colour(150, 150, 150);
        int k = 0;
        if (n != nullptr) {
          const bool occ = tree.isNodeOccupied(n);
          colour = occ ? cv::Vec3b(0, 0, 0) : cv::Vec3b(255, 255, 255);
          k = occ ? 2 : 1;
        }
        ++counts[k];
        slice.at<cv::Vec3b>(r, c) = colour;
      }
    }
    cv::Mat roi = img(cv::Rect(x0, title_h, sw, sh));
    cv::resize(slice, roi, roi.size(), 0, 0, cv::INTER_NEAREST);
    for (const Eigen::Vector3d& p : path) {
      const int c = static_cast<int>((p.x() - lo[0]) / res * scale);
      const int r = static_cast<int>((hi[1] - p.y()) / res * scale);
      if (c < 0 || c >= sw || r < 0 || r >= sh) continue;
      const bool near = std::abs(p.z() - zs[s]) <= 1.0;
      cv::circle(img, cv::Point(x0 + c, r + title_h), near ? 2 : 1,
                 near ? cv::Scalar(0, 0, 200) : cv::Scalar(120, 120, 255), cv::FILLED);
    }
    char title[128];
    std::snprintf(title, sizeof title, "z=%.1f m: free %.0f%% unknown %.0f%%", zs[s],
                  100.0 * counts[1] / (w * h), 100.0 * counts[0] / (w * h));
    cv::putText(img, title, cv::Point(x0 + 2, 17), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  if (!count_box.empty()) {
    // The states of the leaf centres inside a box (the inside of a building: what no sensor
    // can see should stay unknown).
    std::size_t n[3] = {0, 0, 0};
    for (double x = count_box[0] + 0.5 * res; x < count_box[3]; x += res)
      for (double y = count_box[1] + 0.5 * res; y < count_box[4]; y += res)
        for (double z = count_box[2] + 0.5 * res; z < count_box[5]; z += res) {
          const octomap::OcTreeNode* node = tree.search(x, y, z);
          ++n[node == nullptr ? 0 : (tree.isNodeOccupied(node) ? 2 : 1)];
        }
    std::cout << "map_slices: count box: free " << n[1] << " occupied " << n[2] << " unknown "
              << n[0] << "\n";
  }
  if (!cv::imwrite(out_path, img)) {
    std::cerr << "map_slices: cannot write " << out_path << "\n";
    return 1;
  }
  std::cout << "map_slices: " << zs.size() << " slices of " << w << " x " << h << " px (" << res
            << " m) -> " << out_path << "\n";
  return 0;
}
