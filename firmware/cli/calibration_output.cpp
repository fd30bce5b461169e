#include "firmware/cli/calibration_output.hpp"

#include <sys/stat.h>

#include <cstdio>

namespace cli {

int loadCalibrationConfig(Args& a, const char* config_path, fw::config::LoadedConfig& conf, const char*& out_path,
                          char* default_out, size_t n) {
  if (config_path != nullptr) {
    fw::ErrorText errs[8];
    uint32_t n_err = 0;
    if (fw::config::loadConfig(config_path, conf, errs, 8, &n_err) != fw::Status::Ok) {
      for (uint32_t i = 0; i < n_err; ++i) std::fprintf(stderr, "%s\n", errs[i].text);
      return a.fail("%s: fix the configuration first (backreach config check)", config_path), 1;
    }
  }
  if (out_path == nullptr) {
    if (config_path != nullptr) std::snprintf(default_out, n, "%s.calibrated", config_path);
    else std::snprintf(default_out, n, "backreach-calibrated.toml");
    out_path = default_out;
  }
  return -1;
}

bool confirmReplace(const char* out_path, bool yes) {
  struct stat st;
  if (yes || stat(out_path, &st) != 0) return true;
  std::fprintf(stderr, "calibrate: %s exists; replace it with the calibration? [y/N] ", out_path);
  char line[16] = {};
  if (std::fgets(line, sizeof line, stdin) != nullptr && (line[0] == 'y' || line[0] == 'Y')) return true;
  std::fprintf(stderr, "\ncalibrate: %s not replaced; nothing done (use --out for another file)\n", out_path);
  return false;
}

void printPoseChange(const char* pose_key, const char* was_label, const fw::config::PoseSpec& fitted,
                     const fw::config::PoseSpec& was, const fw::calib::PoseDelta& change) {
  std::fprintf(stderr, "calibrate: %s position_m = [%.4f, %.4f, %.4f]  rotation_deg = [%.2f, %.2f, %.2f]\n", pose_key,
               double(fitted.position_m[0]), double(fitted.position_m[1]), double(fitted.position_m[2]),
               double(fitted.rotation_deg[0]), double(fitted.rotation_deg[1]), double(fitted.rotation_deg[2]));
  std::fprintf(stderr,
               "calibrate: %s position_m = [%.4f, %.4f, %.4f]  rotation_deg = [%.2f, %.2f, %.2f]"
               "  (moved %.1f mm, turned %.2f deg)\n",
               was_label, double(was.position_m[0]), double(was.position_m[1]), double(was.position_m[2]),
               double(was.rotation_deg[0]), double(was.rotation_deg[1]), double(was.rotation_deg[2]),
               double(change.distance_mm), double(change.angle_deg));
}

}  // namespace cli
