#include "rt_pipeline/outlier_filter.hpp"

#include <algorithm>
#include <cmath>

namespace rt {

void OutlierFilter::keepAll(uint32_t n) {
  for (uint32_t i = 0; i < n; ++i) keep_[i] = 1;
  stats_ = {};
  stats_.kept = n;
}

fw::Status OutlierFilter::run(const NeighbourView& knn, uint32_t k0, float alpha) {
  const uint32_t n = knn.size();
  const uint32_t k = knn.k;
  stats_ = {};
  if (n == 0) return fw::Status::Ok;
  if (k0 >= k) return fw::Status::InvalidArg;
  double sum = 0, sq_sum = 0;
  const double inv = 1.0 / double(k - k0);
  for (uint32_t i = 0; i < n; ++i) {
    const auto d2 = knn.sqDistances(i);
    double s = 0;
    if (k0 == 0) {
      for (uint32_t j = 0; j < k; ++j) s += std::sqrt(double(d2[j]));
    } else {
      // The lists are unordered: partition off the k0 nearest, then average the rest.
      float buf[cfg::kMaxK];
      std::copy(d2.begin(), d2.end(), buf);
      std::nth_element(buf, buf + k0, buf + k);
      for (uint32_t j = k0; j < k; ++j) s += std::sqrt(double(buf[j]));
    }
    const float di = static_cast<float>(s * inv);
    dist_[i] = di;
    sum += di;
    sq_sum += di * di;  // float product, as PCL forms it
  }
  const double mean = sum / n;
  const double var = n > 1 ? (sq_sum - sum * sum / n) / (n - 1) : 0.0;
  const double sd = std::sqrt(var > 0 ? var : 0.0);
  const double thr = mean + double(alpha) * sd;
  uint32_t kept = 0;
  for (uint32_t i = 0; i < n; ++i) {
    keep_[i] = dist_[i] <= thr ? 1 : 0;
    kept += keep_[i];
  }
  stats_ = {mean, sd, thr, kept};
  return fw::Status::Ok;
}

}  // namespace rt
