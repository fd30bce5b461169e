#include "firmware/boards/system.hpp"

namespace boards {

fw::Status System::init(const BoardConfig& config, fw::ErrorText* what) {
  if (what) what->clear();
  app_.reset();
  board_ = config.tof == BoardConfig::Tof::Sim ? makeSimBoard() : makeKioskBoard();
  FW_TRY(board_->init(config, what));
  app_ = std::make_unique<app::KioskApp>(board_->hal());
  return app_->init(board_->appConfig(config), what);
}

}  // namespace boards
