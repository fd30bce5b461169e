#include "drivers/usb_tof/libusb_link.hpp"

#include <libusb.h>

#include <ctime>
#include <new>

#include "drivers/libusb/libusb_events.hpp"

namespace drv::usbtof {

namespace {

// libusb error codes -> fw::Status, at the driver's edge.
fw::Status mapError(int r) {
  switch (r) {
    case LIBUSB_SUCCESS: return fw::Status::Ok;
    case LIBUSB_ERROR_NO_DEVICE: return fw::Status::Disconnected;
    case LIBUSB_ERROR_NOT_FOUND: return fw::Status::Disconnected;
    case LIBUSB_ERROR_BUSY: return fw::Status::Busy;
    case LIBUSB_ERROR_TIMEOUT: return fw::Status::Timeout;
    case LIBUSB_ERROR_PIPE: return fw::Status::InvalidArg;  // the device stalled the request
    case LIBUSB_ERROR_INVALID_PARAM: return fw::Status::InvalidArg;
    case LIBUSB_ERROR_NO_MEM: return fw::Status::NoSpace;
    case LIBUSB_ERROR_NOT_SUPPORTED: return fw::Status::Unsupported;
    case LIBUSB_ERROR_ACCESS: return fw::Status::Busy;
    default: return fw::Status::IoError;
  }
}

}  // namespace

LibusbLink::LibusbLink(const LibusbLinkParams& params) : params_(params) {}

LibusbLink::~LibusbLink() {
  if (ctx_ != nullptr) {
    (void)stopStreaming(250);
    close();
    hotplug_.stop();
  }
  for (Slot& s : slots_)
    if (s.xfer != nullptr && !s.in_flight) libusb_free_transfer(s.xfer);
  if (ctx_ != nullptr) libusb_exit(ctx_);
}

fw::Status LibusbLink::init() {
  if (ctx_ != nullptr) return fw::Status::Ok;
  if (params_.transfers == 0 || params_.transfers > kMaxTransfers) return fw::Status::InvalidArg;
  if (params_.transfer_bytes < kMaxPacketSize || params_.transfer_bytes % kMaxPacketSize != 0 ||
      params_.transfer_bytes > (1u << 20))
    return fw::Status::InvalidArg;
  ring_mem_.reset(new (std::nothrow) uint8_t[size_t{params_.transfers} * params_.transfer_bytes]);
  if (!ring_mem_) return fw::Status::NoSpace;
  for (uint32_t i = 0; i < params_.transfers; ++i) {
    slots_[i].xfer = libusb_alloc_transfer(0);
    if (slots_[i].xfer == nullptr) return fw::Status::NoSpace;
    slots_[i].buf = ring_mem_.get() + size_t{i} * params_.transfer_bytes;
    slots_[i].owner = this;
  }
  const int r = libusb_init(&ctx_);
  if (r != LIBUSB_SUCCESS) {
    ctx_ = nullptr;
    return fw::Status::IoError;
  }
  (void)hotplug_.start(ctx_, params_.hotplug_vid, &params_.hotplug_pid, 1);
  return fw::Status::Ok;
}

bool LibusbLink::takeArrival() { return hotplug_.takeArrival(); }

fw::Status LibusbLink::open(uint16_t vid, uint16_t pid, uint32_t index) {
  if (ctx_ == nullptr) return fw::Status::NotReady;
  close();
  libusb_device** list = nullptr;
  const ssize_t n = libusb_get_device_list(ctx_, &list);
  if (n < 0) return mapError(static_cast<int>(n));
  fw::Status result = fw::Status::NotReady;
  uint32_t seen = 0;
  for (ssize_t i = 0; i < n; ++i) {
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(list[i], &d) != LIBUSB_SUCCESS) continue;
    if (d.idVendor != vid || d.idProduct != pid) continue;
    if (seen++ != index) continue;
    libusb_device_handle* h = nullptr;
    int r = libusb_open(list[i], &h);
    if (r != LIBUSB_SUCCESS) {
      result = mapError(r);
      break;
    }
    r = libusb_claim_interface(h, kInterface);
    if (r != LIBUSB_SUCCESS) {
      libusb_close(h);
      result = mapError(r);
      break;
    }
    handle_ = h;
    claimed_ = true;
    gone_ = false;
    halted_ = false;
    result = fw::Status::Ok;
    break;
  }
  libusb_free_device_list(list, 1);
  return result;
}

fw::Status LibusbLink::controlIn(uint8_t request, uint16_t value, uint8_t* data, uint16_t len, uint16_t& got,
                                 uint32_t timeout_ms) {
  got = 0;
  if (handle_ == nullptr) return fw::Status::NotReady;
  const int r = libusb_control_transfer(handle_, kRequestTypeIn, request, value, 0, data, len, timeout_ms);
  if (r < 0) return mapError(r);
  got = static_cast<uint16_t>(r);
  return fw::Status::Ok;
}

fw::Status LibusbLink::controlOut(uint8_t request, uint16_t value, uint32_t timeout_ms) {
  if (handle_ == nullptr) return fw::Status::NotReady;
  const int r = libusb_control_transfer(handle_, kRequestTypeOut, request, value, 0, nullptr, 0, timeout_ms);
  return r < 0 ? mapError(r) : fw::Status::Ok;
}

void LibusbLink::transferCallback(libusb_transfer* t) {
  Slot* slot = static_cast<Slot*>(t->user_data);
  slot->owner->onTransfer(*slot);
}

void LibusbLink::onTransfer(Slot& slot) {
  slot.in_flight = false;
  --in_flight_;
  libusb_transfer* t = slot.xfer;
  switch (t->status) {
    case LIBUSB_TRANSFER_COMPLETED:
      if (streaming_ && sink_ != nullptr)
        sink_->onChunk(slot.buf, static_cast<size_t>(t->actual_length), t->actual_length < t->length);
      if (streaming_) (void)submit(slot);  // keep the ring full; refill() retries a failed resubmit
      return;
    case LIBUSB_TRANSFER_CANCELLED: return;
    case LIBUSB_TRANSFER_NO_DEVICE: gone_ = true; return;
    case LIBUSB_TRANSFER_STALL:
      halted_ = true;  // refill() clears the halt before resubmitting
      [[fallthrough]];
    default:  // ERROR, OVERFLOW, TIMED_OUT: the data of this transfer is lost
      if (streaming_ && sink_ != nullptr) {
        sink_->onTransferError();
        sink_->onChunk(nullptr, 0, true);  // whatever frame was in progress cannot be complete
      }
      return;
  }
}

bool LibusbLink::submit(Slot& slot) {
  if (slot.in_flight || gone_ || handle_ == nullptr) return false;
  libusb_fill_bulk_transfer(slot.xfer, handle_, kBulkInEndpoint, slot.buf, static_cast<int>(params_.transfer_bytes),
                            &LibusbLink::transferCallback, &slot, 0);
  ++submits_;
  const int r = libusb_submit_transfer(slot.xfer);
  if (r == LIBUSB_SUCCESS) {
    slot.in_flight = true;
    ++in_flight_;
    return true;
  }
  if (r == LIBUSB_ERROR_NO_DEVICE) gone_ = true;
  return false;
}

void LibusbLink::refill() {
  if (!streaming_ || gone_ || handle_ == nullptr) return;
  if (halted_ && in_flight_ == 0) {
    if (libusb_clear_halt(handle_, kBulkInEndpoint) == LIBUSB_ERROR_NO_DEVICE) gone_ = true;
    halted_ = false;
  }
  if (halted_) return;  // wait for the ring to drain before clearing the halt
  for (uint32_t i = 0; i < params_.transfers; ++i)
    if (!slots_[i].in_flight) (void)submit(slots_[i]);
}

fw::Status LibusbLink::startStreaming(ChunkSink& sink) {
  if (handle_ == nullptr) return fw::Status::NotReady;
  if (in_flight_ != 0) return fw::Status::Busy;  // a previous cancel never completed
  sink_ = &sink;
  streaming_ = true;
  for (uint32_t i = 0; i < params_.transfers; ++i) {
    slots_[i].owner = this;
    if (!submit(slots_[i]) && gone_) {
      (void)stopStreaming(250);
      return fw::Status::Disconnected;
    }
  }
  if (in_flight_ == 0) {
    streaming_ = false;
    return fw::Status::IoError;
  }
  return fw::Status::Ok;
}

fw::Status LibusbLink::pump(uint32_t timeout_ms) {
  if (ctx_ == nullptr) return fw::Status::NotReady;
  const int r = drv::libusb::handleEventsFor(ctx_, timeout_ms);
  if (r == LIBUSB_ERROR_NO_DEVICE) gone_ = true;
  refill();
  return gone_ ? fw::Status::Disconnected : fw::Status::Ok;
}

fw::Status LibusbLink::stopStreaming(uint32_t bound_ms) {
  streaming_ = false;
  if (ctx_ == nullptr) return fw::Status::Ok;
  for (uint32_t i = 0; i < params_.transfers; ++i)
    if (slots_[i].in_flight) (void)libusb_cancel_transfer(slots_[i].xfer);
  (void)drv::libusb::drainTransfers(ctx_, &in_flight_, bound_ms);
  sink_ = nullptr;
  return in_flight_ == 0 ? fw::Status::Ok : fw::Status::Timeout;
}

fw::Status LibusbLink::resetDevice() {
  if (handle_ == nullptr) return fw::Status::NotReady;
  const int r = libusb_reset_device(handle_);
  // NOT_FOUND: the device re-enumerated under a new address; the handle is dead either way after a reset
  // that fails, and the caller closes and reopens.
  return mapError(r);
}

void LibusbLink::close() {
  if (handle_ == nullptr) return;
  if (claimed_) (void)libusb_release_interface(handle_, kInterface);
  claimed_ = false;
  libusb_close(handle_);
  handle_ = nullptr;
  if (in_flight_ != 0) {
    // libusb dropped the transfers it still tracked for this handle; they will not call back.
    for (uint32_t i = 0; i < params_.transfers; ++i) slots_[i].in_flight = false;
    in_flight_ = 0;
  }
}

}  // namespace drv::usbtof
