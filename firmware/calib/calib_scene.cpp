#include "firmware/calib/calib_scene.hpp"

#include <cstdio>

namespace fw::calib {

void calibrationScene(const Procedure& pr, int64_t t_ns, bool hand, const rt::HandBox& hand_display,
                      rt::SceneSnapshot& out, char* notice, uint32_t notice_chars) {
  out.die_count = 0;
  out.circle_count = 0;
  out.point_count = 0;
  out.dice_moved = 0;
  out.dice_fallen = 0;
  for (uint32_t i = 0; i < pr.targets() && out.die_count < rt::kMaxDice; ++i) {
    const hal::Vec3 p = pr.target(i);
    rt::DieState& d = out.dice[out.die_count++];
    d = rt::DieState{};
    d.x = p.x;
    d.y = p.y;
    d.z = p.z;
    const bool current = !pr.finished() && i == pr.current();
    d.size = current ? kCurrentTargetSize : pr.isTaken(i) ? kTakenTargetSize : kPendingTargetSize;
    d.moved = pr.isTaken(i) ? 1 : 0;
    out.dice_moved += d.moved;
  }
  out.hand = hand ? 1 : 0;
  out.track_state = hand ? rt::TrackState::Tracking : rt::TrackState::NoHand;
  if (hand) out.hand_box = hand_display;
  if (notice == nullptr || notice_chars == 0) return;
  if (pr.finished()) {
    std::snprintf(notice, notice_chars, "CALIBRATION %s  TAKEN %u/%u",
                  pr.refusal() == Refusal::None ? "DONE" : "REFUSED", pr.takenCount(), pr.targets());
  } else {
    const float prog = pr.holdProgress(t_ns);
    std::snprintf(notice, notice_chars, "TARGET %u/%u  HOLD %3.0f%%  TAKEN %u", pr.current() + 1, pr.targets(),
                  double(prog) * 100.0, pr.takenCount());
  }
}

}  // namespace fw::calib
