// `backreach detect` on a PCL-sized cloud (240,000+ points, the size of PCL's
// table_scene_mug_stereo_textured.pcd) at full resolution, against PCL's StatisticalOutlierRemoval.
//
// No such cloud is in the shared data, so the test makes one, deterministically: a tilted table seen by
// a 640x480 depth camera with a mug and a box on it, depth noise growing with the square of the range,
// stereo-like holes and outlier specks at random depths. It writes the cloud as binary PCD, runs the
// tool (`detect --k 30 --k0 0 --alpha 0.1 --downsample none --dump DIR`), reads the inliers back and
// compares them with an oracle computed here: PCL's definition (shared/data/pcl/README.md) restated
// plainly, its k nearest neighbours found by an exact search over a uniform grid written for this test
// (rings of cells grown until the k-th distance lies inside them; the isolated specks by brute force).
// The two must keep the same points up to 0.05% of the cloud (float rounding at the threshold).
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "firmware/io/pcd.hpp"

namespace {

using hal::Vec3;

struct SplitMix {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }
  double gauss() {  // Box-Muller
    const double u = std::max(uniform(), 1e-300), v = uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(6.283185307179586 * v);
  }
};

//! The scene, seen by a 640x480 camera (fx = fy = 525, the principal point at the centre).
std::vector<Vec3> makeTableScene(uint32_t w, uint32_t h, uint64_t seed) {
  SplitMix rng{seed};
  const float fx = 525.0f * float(w) / 640.0f, fy = fx, cx = float(w) / 2, cy = float(h) / 2;
  std::vector<Vec3> pts;
  pts.reserve(size_t{w} * h);
  for (uint32_t v = 0; v < h; ++v) {
    for (uint32_t u = 0; u < w; ++u) {
      const double un = double(u) / w, vn = double(v) / h;
      if (rng.uniform() < 0.18) continue;                             // stereo holes: no depth there (PCL's NaN points)
      double z = 0.9 + 0.5 * vn;                                      // the table, tilted away from the camera
      const double mu = (un - 0.42) / 0.08, mv = (vn - 0.45) / 0.12;  // the mug: a cylinder's front
      if (mu * mu < 1 && std::fabs(mv) < 1) z -= 0.06 * std::sqrt(1 - mu * mu) + 0.05;
      if (un > 0.62 && un < 0.8 && vn > 0.3 && vn < 0.55) z -= 0.08;  // a box
      z += 0.0015 * z * z * rng.gauss();                              // depth noise ~ z^2
      if (rng.uniform() < 0.004) z = 0.5 + 1.5 * rng.uniform();       // an outlier speck
      const float zf = float(z);
      pts.push_back({(float(u) - cx) * zf / fx, (float(v) - cy) * zf / fy, zf});
    }
  }
  return pts;
}

//! PCL's StatisticalOutlierRemoval(mean_k = k, stddev_mul = alpha) on `p`: true for the inliers.
std::vector<bool> pclSor(const std::vector<Vec3>& p, uint32_t k, double alpha) {
  const size_t n = p.size();
  // Exact k-nearest search over a uniform grid: points sorted by cell, a query's cells looked up by
  // binary search over the sorted keys.
  const float cell = 0.006f;
  Vec3 lo = p[0];
  for (const Vec3& q : p) lo = {std::min(lo.x, q.x), std::min(lo.y, q.y), std::min(lo.z, q.z)};
  auto cellOf = [&](const Vec3& q, int64_t c[3]) {
    c[0] = int64_t((q.x - lo.x) / cell);
    c[1] = int64_t((q.y - lo.y) / cell);
    c[2] = int64_t((q.z - lo.z) / cell);
  };
  auto key = [](int64_t a, int64_t b, int64_t c) { return uint64_t(a) << 42 | uint64_t(b) << 21 | uint64_t(c); };
  std::vector<std::pair<uint64_t, uint32_t>> byCell(n);
  for (size_t i = 0; i < n; ++i) {
    int64_t c[3];
    cellOf(p[i], c);
    byCell[i] = {key(c[0], c[1], c[2]), uint32_t(i)};
  }
  std::sort(byCell.begin(), byCell.end());
  auto d2Of = [&](size_t i, size_t j) {  // in float, as PCL's search returns it
    const float dx = p[i].x - p[j].x, dy = p[i].y - p[j].y, dz = p[i].z - p[j].z;
    return dx * dx + dy * dy + dz * dz;
  };
  std::vector<float> dist(n);
  std::vector<float> cand;
  for (size_t i = 0; i < n; ++i) {
    int64_t c[3];
    cellOf(p[i], c);
    bool done = false;
    for (int64_t r = 1; r <= 4 && !done; ++r) {
      cand.clear();
      for (int64_t a = c[0] - r; a <= c[0] + r; ++a)
        for (int64_t b = c[1] - r; b <= c[1] + r; ++b)
          for (int64_t e = c[2] - r; e <= c[2] + r; ++e) {
            if (a < 0 || b < 0 || e < 0) continue;
            const uint64_t kk = key(a, b, e);
            auto it = std::lower_bound(byCell.begin(), byCell.end(), std::make_pair(kk, uint32_t(0)));
            for (; it != byCell.end() && it->first == kk; ++it)
              if (it->second != i) cand.push_back(d2Of(i, it->second));
          }
      if (cand.size() < k) continue;
      std::nth_element(cand.begin(), cand.begin() + (k - 1), cand.end());
      // Every point outside the searched cube lies farther than r cells from the query.
      if (std::sqrt(double(cand[k - 1])) <= double(r) * cell) done = true;
    }
    if (!done) {  // an isolated speck: every other point
      cand.clear();
      for (size_t j = 0; j < n; ++j)
        if (j != i) cand.push_back(d2Of(i, j));
      std::nth_element(cand.begin(), cand.begin() + (k - 1), cand.end());
    }
    double s = 0;
    for (uint32_t j = 0; j < k; ++j) s += std::sqrt(double(cand[j]));
    dist[i] = float(s / k);  // PCL: the mean in double, stored as float
  }
  double sum = 0, sq_sum = 0;
  for (size_t i = 0; i < n; ++i) {
    sum += dist[i];
    sq_sum += dist[i] * dist[i];  // the product in float, as PCL forms it
  }
  const double mean = sum / double(n);
  const double var = (sq_sum - sum * sum / double(n)) / double(n - 1);
  const double threshold = mean + alpha * std::sqrt(var);
  std::vector<bool> keep(n);
  for (size_t i = 0; i < n; ++i) keep[i] = dist[i] <= threshold;
  return keep;
}

std::string run(const std::string& cmd) {
  std::string out;
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return out;
  char buf[4096];
  size_t got;
  while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, got);
  return pclose(f) == 0 ? out : "FAILED: " + out;
}

TEST(DetectPcl, FullResolutionCloudKeepsPclsStatisticalOutlierRemovalInliers) {
#ifndef BACKREACH_CLI
  GTEST_SKIP() << "skipped: the backreach tool is not built with this test";
#else
  const std::string emulator = BACKREACH_EMULATOR;
  // 640x480 with holes: about 250,000 points, as PCL's table_scene_mug_stereo_textured.pcd.
  const std::vector<Vec3> cloud = makeTableScene(640, 480, 20261217);
  ASSERT_GT(cloud.size(), 240'000u);
  std::printf("cloud: %zu points%s\n", cloud.size(), emulator.empty() ? "" : " (the tool runs under emulation)");

  char dir[] = "/tmp/backreach-detect-pcl-XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string in = std::string(dir) + "/table_scene.pcd", dump = std::string(dir) + "/dump";
  fw::io::PointCloud pc;
  pc.points = cloud;
  pc.width = uint32_t(cloud.size());
  pc.height = 1;
  fw::ErrorText err;
  ASSERT_EQ(fw::io::writePcd(in.c_str(), pc, fw::io::PcdEncoding::Binary, &err), fw::Status::Ok) << err.text;

  const std::string cmd = (emulator.empty() ? "" : emulator + " ") + std::string(BACKREACH_CLI) + " detect " + in +
                          " --k 30 --k0 0 --alpha 0.1 --downsample none --dump " + dump + " 2>&1";
  const std::string json = run(cmd);
  ASSERT_EQ(json.rfind("FAILED", 0), std::string::npos) << json;
  EXPECT_NE(json.find("\"downsample\":\"none\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"cloud\":" + std::to_string(cloud.size())), std::string::npos)
      << "every point reaches the neighbour search: " << json;

  fw::io::PointCloud kept;
  ASSERT_EQ(fw::io::readPcd((dump + "/2_inliers.pcd").c_str(), &kept, &err), fw::Status::Ok) << err.text;
  // The inliers come out in input order: match them to the input as a subsequence.
  std::vector<bool> ours(cloud.size(), false);
  size_t j = 0;
  for (size_t i = 0; i < cloud.size() && j < kept.points.size(); ++i) {
    const Vec3& a = cloud[i];
    const Vec3& b = kept.points[j];
    if (a.x == b.x && a.y == b.y && a.z == b.z) ours[i] = true, ++j;
  }
  ASSERT_EQ(j, kept.points.size()) << "the inliers are input points, in input order";

  const std::vector<bool> pcl = pclSor(cloud, 30, 0.1);
  size_t pcl_kept = 0, diff = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    pcl_kept += pcl[i];
    diff += pcl[i] != ours[i];
  }
  std::printf("PCL's definition keeps %zu, detect keeps %zu; symmetric difference %zu (%.4f%% of the cloud)\n",
              pcl_kept, kept.points.size(), diff, 100.0 * double(diff) / double(cloud.size()));
  EXPECT_GT(pcl_kept, cloud.size() / 2);
  EXPECT_LT(pcl_kept, cloud.size()) << "the specks are outliers";
  EXPECT_LE(double(diff), 0.0005 * double(cloud.size()));

  std::remove(in.c_str());
  for (const char* f : {"1_cloud.pcd", "2_inliers.pcd", "3_hand_cluster.pcd"}) std::remove((dump + "/" + f).c_str());
  rmdir(dump.c_str());
  rmdir(dir);
#endif
}

}  // namespace
