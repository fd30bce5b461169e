// A contact sheet of rendered frames: one PNG with a grid of thumbnails of the snapshot frames of a run,
// each labelled with its frame number and time ("#240 10.8S"), so that a person sees the whole run (the
// hand toppling the wall) in one image.
//
// Layout (all in pixels of the sheet): `margin` around and between the cells; a cell is a thumbnail of
// tile_width x tile_height above a label band of (kGlyphHeight + 2) * label_scale rows (none when
// label_scale is 0). Cell i sits at column i % columns, row i / columns, in the order the frames came:
//   x = margin + col * (tile_width + margin),  y = margin + row * (tile_height + band + margin).
// The frame is fitted into the thumbnail with its aspect ratio kept (scaled down or up), centred, and the
// rest of the thumbnail is filled with `letterbox`. Downscaling is an exact area average (a box filter
// with fractional pixel coverage, integer arithmetic, rounded), so a solid frame stays exactly solid and
// the result is bit-identical across architectures. The label is drawn with the overlay's 5x7 font
// (render/font5x7.hpp: upper case only, so "s" shows as "S"; '#' is drawn from a glyph of our own, the
// font has none) in `label` on the band's `background`, clipped to the cell's width.
//
// When the grid is full (the run length is not known in advance): the sheet keeps every stride-th call of
// add() (0-based: calls 0, stride, 2 * stride, ...), stride starting at 1. When a call that is due arrives
// and every cell is taken, every second tile is dropped (tiles 0, 2, 4, ... are packed to the front, in
// order), the stride doubles, and the call is kept if it is still due under the new stride. So the sheet
// always spans the whole run from its first frame, evenly spaced, in order, between half-full and full;
// the newest tile is at most stride - 1 calls older than the latest call. add() never returns NoSpace.
//
// Memory: init() reserves the canvas and the per-tile records (start-up); add() makes no allocation and
// runs in time bounded by the frame's size (plus one cell-by-cell re-pack of the canvas when full). write()
// allocates (PNG encoding, a cropped copy) and is for the end of a run, not for the frame loop.
// Not thread-safe: one thread (the render thread) owns a ContactSheet.
#pragma once

#include <cstdint>
#include <vector>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "firmware/io/image.hpp"
#include "firmware/io/file_bytes.hpp"

namespace render {

//! Largest width or height of the sheet init() accepts.
inline constexpr uint32_t kMaxContactSheetSide = 4096;
//! Largest number of cells (columns * rows).
inline constexpr uint32_t kMaxContactSheetTiles = 1024;
//! Largest label_scale.
inline constexpr uint32_t kMaxContactSheetLabelScale = 8;
//! Largest frame side add() accepts (the PNG writer's limit).
inline constexpr uint32_t kMaxContactSheetFrameSide = fw::io::kMaxImageSide;

struct ContactSheetConfig {
  uint32_t columns = 4, rows = 3;                //!< the grid: 1..kMaxContactSheetTiles cells
  uint32_t tile_width = 266, tile_height = 160;  //!< one thumbnail (the label band is extra), each >= 1
  uint32_t margin = 4;                           //!< around and between cells
  uint32_t label_scale = 1;                      //!< font pixel size; 0 = no labels (and no label band)
  //! Labels show the time since the first frame added (true) or t_ns as given (false).
  bool time_from_first = true;
  uint8_t background[3] = {24, 24, 24};  //!< margins, label bands and empty cells
  uint8_t letterbox[3] = {0, 0, 0};      //!< the thumbnail's area outside the fitted frame
  uint8_t label[3] = {255, 255, 255};    //!< label text
};

class ContactSheet {
 public:
  ContactSheet() = default;
  ContactSheet(const ContactSheet&) = delete;
  ContactSheet& operator=(const ContactSheet&) = delete;

  //! Reserves the canvas and clears it to `background` (start-up; may be called again to start over).
  //! InvalidArg (and the sheet is left uninitialised) for zero columns, rows, tile_width or tile_height,
  //! more than kMaxContactSheetTiles cells, label_scale above kMaxContactSheetLabelScale, or a sheet wider or
  //! taller than kMaxContactSheetSide.
  fw::Status init(const ContactSheetConfig& c);

  //! Offers one frame: 8-bit RGB, interleaved, rows top to bottom, no row padding (width * height * 3
  //! bytes). When the stride scheme keeps it (see the header comment), downscales it into the next cell
  //! and draws its label "#<frame> <seconds, one decimal>S". No allocation. Ok whether kept or skipped
  //! (tiles() tells); InvalidArg, and the frame does not count as a call, before init() or for a null
  //! pointer or a side of 0 or above kMaxContactSheetFrameSide. Never NoSpace.
  fw::Status add(const uint8_t* rgb, uint32_t width, uint32_t height, uint64_t frame, int64_t t_ns);

  //! Tiles on the sheet now (0..columns * rows).
  uint32_t tiles() const { return tiles_; }
  //! add() calls accepted since init().
  uint64_t offered() const { return offered_; }
  //! Every stride-th call is kept (1, 2, 4, ...).
  uint64_t stride() const { return stride_; }
  //! The frame number and time (as passed to add()) of tile i < tiles().
  uint64_t tileFrame(uint32_t i) const { return slots_[i].frame; }
  int64_t tileTimeNs(uint32_t i) const { return slots_[i].t_ns; }

  //! The whole canvas (every cell, empty ones in `background`).
  const fw::io::ImageRgb8& canvas() const { return canvas_; }

  //! Writes the sheet as an 8-bit RGB PNG, cropped to the rows of cells in use (the full width always).
  //! InvalidArg before init(), NotReady when no frame has been added, IoError (PNG encoding or the file)
  //! with the reason in `err`.
  fw::Status write(const char* path, fw::ErrorText* err) const;

 private:
  struct Slot {
    uint64_t frame = 0;
    int64_t t_ns = 0;
  };
  void cellOrigin(uint32_t i, uint32_t* x, uint32_t* y) const;
  void fillRect(uint32_t x, uint32_t y, uint32_t w, uint32_t h, const uint8_t rgb[3]);
  void repack();
  void drawTile(uint32_t i, const uint8_t* rgb, uint32_t width, uint32_t height);
  void drawLabel(uint32_t i, const Slot& s);

  ContactSheetConfig cfg_{};
  bool ready_ = false;
  uint32_t band_ = 0;  // label band height
  uint32_t tiles_ = 0;
  uint64_t offered_ = 0;
  uint64_t stride_ = 1;
  int64_t t_first_ns_ = 0;
  fw::io::ImageRgb8 canvas_;
  std::vector<Slot> slots_;
};

}  // namespace render
