#include "rt_pipeline/pipeline.hpp"

#include <algorithm>
#include <cmath>

#include "rt_pipeline/hand_box.hpp"

namespace rt {

Pipeline::Pipeline(const PipelineParams& p, const hal::Clock& clock) : p_(p), clock_(clock), tracker_(p_) {
  bg_.relearn(p_.background_frames);
}

void Pipeline::configure(const PipelineParams& p) {
  p_ = p;
  bg_.relearn(p_.background_frames);
  tracker_.reset();
}

void Pipeline::setPointBudget(uint32_t points) {
  p_.point_budget = std::clamp(points, 100u, std::max(knn_.maxPoints(), 100u));
}

void Pipeline::relearnBackground() { bg_.relearn(p_.background_frames); }

fw::Status Pipeline::reserve(uint32_t max_pixels, uint32_t max_points) {
  if (max_pixels > cfg::kMaxFramePixels || max_points == 0 || max_points > cfg::kMaxFramePixels)
    return fw::Status::InvalidArg;
  if (max_pixels > 0) {
    FW_TRY(pixels_.reserve(max_pixels, max_points));
    FW_TRY(bg_.reserve(max_pixels));
    bg_.relearn(p_.background_frames);
  }
  const uint32_t workers = std::max(p_.workers, pool_.workers());
  FW_TRY(knn_.reserve(max_points, std::min(std::max(p_.k, cfg::kNeighbourEntriesPerPoint), cfg::kMaxK), workers));
  FW_TRY(sor_.reserve(max_points));
  if (p_.workers > 1 && pool_.workers() == 1) {  // start-up: the pool's threads, once
    FW_TRY(pool_.start(p_.workers));
    sor_.setPool(&pool_, p_.worker_timeout_ns);
    knn_.setPool(&pool_, p_.worker_timeout_ns);
  }
  return clusterer_.reserve(max_points);
}

uint32_t Pipeline::pointsFor(uint16_t w, uint16_t h, const PipelineParams& p) {
  const uint32_t pixels = uint32_t{w} * h;
  switch (p.downsample) {
    case DownsampleMode::None: return pixels;
    case DownsampleMode::TwoByTwo: return uint32_t{uint32_t(w + 1) / 2} * (uint32_t(h + 1) / 2);
    case DownsampleMode::Adaptive: break;
  }
  return std::min(pixels, std::max(p.point_budget, 1u));
}

fw::Status Pipeline::reserveFor(uint16_t w, uint16_t h) {
  if (w == 0 || h == 0) return fw::Status::InvalidArg;
  return reserve(uint32_t{w} * h, pointsFor(w, h, p_));
}

fw::Status Pipeline::processFrame(const hal::TofFrameView& f, FrameResult& out) {
  out = {};
  out.seq = f.seq;
  out.t_capture_ns = f.t_capture_ns;
  // A pool worker that timed out is still on its range of an earlier frame, reading the cloud, the grid and
  // the neighbour lists: nothing of those may be rewritten until it is idle again (a stage fault, counted).
  if (pool_.faulted()) return fw::Status::Timeout;
  const int64_t t0 = clock_.nowNs();
  out.counts.point_budget = p_.downsample == DownsampleMode::Adaptive ? p_.point_budget : 0;
  const fw::Status s = pixels_.run(f, p_, bg_, out.counts);
  out.stage_ns[kStagePixels] = clock_.nowNs() - t0;
  if (s == fw::Status::NotReady) {
    cloud_ = {};
    tracker_.update(false, {}, NoHandReason::LearningBackground, f.t_capture_ns, out);
    return fw::Status::Ok;
  }
  FW_TRY(s);
  cloud_ = pixels_.cloud();
  return detect(out);
}

fw::Status Pipeline::processCloud(std::span<const Point> cloud, FrameResult& out) {
  out = {};
  if (cloud.size() > knn_.maxPoints()) return fw::Status::NoSpace;
  out.counts.input_pixels = out.counts.valid = out.counts.amplitude = out.counts.background = out.counts.cloud =
      static_cast<uint32_t>(cloud.size());
  cloud_ = cloud;
  return detect(out);
}

uint32_t Pipeline::choose(bool& gated, FrameResult& out) const {
  const auto cl = clusterer_.clusters();
  Point g{};
  const bool use_gate = tracker_.gate(g);
  // Two passes: inside the gate first; if nothing there, every cluster (a re-acquisition).
  for (int pass = use_gate ? 0 : 1; pass < 2; ++pass) {
    uint32_t best = Clusterer::kNone;
    float best_score = 0;
    out.rejected_count = 0;
    auto reject = [&](uint32_t c, RejectReason why) {
      if (out.rejected_count < kMaxRejected)
        out.rejected[out.rejected_count] = {c, cl[c].points, cl[c].sizeM(), cl[c].centroid_range_m, why};
      ++out.rejected_count;
    };
    for (uint32_t c = 0; c < cl.size(); ++c) {
      if (pass == 0 && hal::norm(cl[c].centroid - g) > p_.gate_m) continue;
      // Hand-sized: enough points for the box fit, and physically large enough (a speck in front of the
      // hand can have as many points as a hand at a coarser stride).
      if (cl[c].points < p_.min_hand_points) {
        reject(c, RejectReason::TooFewPoints);
        continue;
      }
      if (cl[c].sizeM() < p_.min_hand_size_m) {
        reject(c, RejectReason::TooSmall);
        continue;
      }
      float score = 0;
      switch (p_.rule) {
        case ClusterRule::Largest: score = float(cl[c].points); break;
        case ClusterRule::Nearest: score = -cl[c].centroid_range_m; break;
        case ClusterRule::InVolume:
          if (cl[c].in_volume < p_.min_hand_points) {
            reject(c, RejectReason::OutsideVolume);
            continue;
          }
          score = float(cl[c].in_volume);
          break;
      }
      if (best == Clusterer::kNone || score > best_score) {
        best = c;
        best_score = score;
      }
    }
    if (best != Clusterer::kNone) {
      gated = pass == 0;
      return best;
    }
  }
  return Clusterer::kNone;
}

fw::Status Pipeline::detect(FrameResult& out) {
  StageCounts& c = out.counts;
  const uint32_t n = static_cast<uint32_t>(cloud_.size());
  int64_t t = clock_.nowNs();
  auto lap = [&](uint8_t stage) {
    const int64_t now = clock_.nowNs();
    out.stage_ns[stage] = now - t;
    t = now;
  };
  auto noHand = [&](NoHandReason r) {
    tracker_.update(false, {}, r, out.t_capture_ns, out);
    return fw::Status::Ok;
  };
  if (n == 0) return noHand(NoHandReason::NoForeground);

  FW_TRY(knn_.build(cloud_, p_.k));
  lap(kStageKnn);

  if (p_.outliers && knn_.k() > p_.k0) {
    FW_TRY(sor_.run(knn_.view(), p_.k0, p_.alpha));
  } else {
    sor_.keepAll(n);
  }
  c.inliers = sor_.stats().kept;
  lap(kStageOutliers);

  clusterer_.run(cloud_, knn_.view(), sor_.mask(), p_.cluster_tolerance_m, p_.min_cluster_points, p_.volume,
                 p_.camera_to_display);
  c.clusters = static_cast<uint32_t>(clusterer_.clusters().size());
  c.small_clusters = clusterer_.smallClusters();
  lap(kStageCluster);

  bool gated = false;
  const uint32_t chosen = c.clusters ? choose(gated, out) : Clusterer::kNone;
  HandBox raw{};
  bool ok = false;
  NoHandReason reason = NoHandReason::NoCluster;
  if (chosen != Clusterer::kNone) {
    c.selected = clusterer_.clusters()[chosen].points;
    out.cluster_index = int32_t(chosen);
    out.gated = gated;
    ok = fitHandBox(cloud_, clusterer_.labels(), chosen, raw) && raw.points >= p_.min_hand_points;
    if (!ok) reason = NoHandReason::TooFewPoints;
  } else if (c.clusters > 0) {
    reason = NoHandReason::TooFewPoints;
  }
  out.detected = ok;
  tracker_.update(ok, raw, ok ? NoHandReason::None : reason, out.t_capture_ns, out);
  lap(kStageHandBox);
  return fw::Status::Ok;
}

}  // namespace rt
