#include "tests/drivers/usbfs_emulator.hpp"

#include <errno.h>
#include <linux/ioctl.h>
#include <linux/usbdevice_fs.h>
#include <time.h>
#include <umockdev.h>

#include <cstdio>
#include <cstring>

namespace emu {

namespace {
constexpr const char* kDevNode = "/dev/bus/usb/001/001";
constexpr const char* kSysPath = "/sys/devices/usb1";
}  // namespace

usbdevfs_urb* Urb::urb() const { return reinterpret_cast<usbdevfs_urb*>(data->data); }
unsigned long Urb::clientAddr() const { return data->client_addr; }
usbdevfs_iso_packet_desc* Urb::isoPackets() const {
  return reinterpret_cast<usbdevfs_urb*>(static_cast<uintptr_t>(data->client_addr))->iso_frame_desc;
}

void UsbfsEmulator::attach(const std::string& sysfs_record) {
  record_ = sysfs_record;
  testbed_ = umockdev_testbed_new();
  if (testbed_ == nullptr) {
    std::snprintf(error_, sizeof error_, "umockdev_testbed_new failed");
    return;
  }
  handler_ = umockdev_ioctl_base_new();
  g_signal_connect_after(handler_, "handle-ioctl", G_CALLBACK(&UsbfsEmulator::handleIoctlThunk), this);
  GError* err = nullptr;
  if (!umockdev_testbed_attach_ioctl(testbed_, kDevNode, handler_, &err)) {
    std::snprintf(error_, sizeof error_, "attach_ioctl: %s", err ? err->message : "?");
    if (err) g_error_free(err);
    return;
  }
  if (!umockdev_testbed_add_from_string(testbed_, record_.c_str(), &err)) {
    std::snprintf(error_, sizeof error_, "add_from_string: %s", err ? err->message : "?");
    if (err) g_error_free(err);
    return;
  }
  ok_ = true;
}

void UsbfsEmulator::detach() {
  if (testbed_ != nullptr && handler_ != nullptr) (void)umockdev_testbed_detach_ioctl(testbed_, kDevNode, nullptr);
  if (handler_ != nullptr) g_object_unref(handler_);
  handler_ = nullptr;
}

bool UsbfsEmulator::replaceRecord(const std::string& sysfs_record) {
  if (!ok_) return false;
  umockdev_testbed_remove_device(testbed_, kSysPath);
  record_ = sysfs_record;
  GError* err = nullptr;
  if (!umockdev_testbed_add_from_string(testbed_, record_.c_str(), &err)) {
    std::fprintf(stderr, "emulator: replacing the device's record failed: %s\n", err ? err->message : "?");
    if (err) g_error_free(err);
    return false;
  }
  return true;
}

UsbfsEmulator::~UsbfsEmulator() {
  detach();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    release(done_);
  }
  if (testbed_ != nullptr) g_object_unref(testbed_);
}

int64_t UsbfsEmulator::nowNs() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

void UsbfsEmulator::unplug() {
  std::lock_guard<std::mutex> lock(mutex_);
  present_ = false;
  streaming_ = false;
  onUnplug();
}

void UsbfsEmulator::replug() {
  std::lock_guard<std::mutex> lock(mutex_);
  present_ = true;
  streaming_ = false;
  stalled_ = false;
  onReplug();
}

void UsbfsEmulator::unplugAndRemove() {
  unplug();
  if (!ok_) return;
  umockdev_testbed_uevent(testbed_, kSysPath, "remove");
  if (remove_record_ == RemoveRecord::Yes) umockdev_testbed_remove_device(testbed_, kSysPath);
}

void UsbfsEmulator::replugAndAdd() {
  replug();
  if (!ok_) return;
  if (remove_record_ == RemoveRecord::Yes) {
    GError* err = nullptr;
    if (!umockdev_testbed_add_from_string(testbed_, record_.c_str(), &err)) {
      std::fprintf(stderr, "emulator: re-adding the device failed: %s\n", err ? err->message : "?");
      if (err) g_error_free(err);
      return;
    }
  }
  umockdev_testbed_uevent(testbed_, kSysPath, "add");
}

void UsbfsEmulator::stall() {
  std::lock_guard<std::mutex> lock(mutex_);
  stalled_ = true;
}

void UsbfsEmulator::endAll(std::deque<Urb>& q, int status) {
  for (Urb& u : q) {
    u.status = status;
    u.actual = 0;
    // Written into the client's memory at the reap, by the file that owns it (no other thread's request is
    // running then, and the file is open).
    if (u.urb()->type == USBDEVFS_URB_TYPE_ISO) u.fail_packets = status;
    done_.push_back(u);
  }
  q.clear();
}

bool UsbfsEmulator::take(std::deque<Urb>& q, unsigned long client_addr, Urb& out) {
  for (auto it = q.begin(); it != q.end(); ++it) {
    if (it->clientAddr() != client_addr || !owned(*it)) continue;
    out = *it;
    q.erase(it);
    return true;
  }
  return false;
}

void UsbfsEmulator::dropClosed(std::deque<Urb>& q) {
  for (auto it = q.begin(); it != q.end();) {
    if (it->file == nullptr || umockdev_ioctl_client_get_connected(it->file)) {
      ++it;
      continue;
    }
    umockdev_ioctl_data_unref(it->data);
    g_object_unref(it->file);
    it = q.erase(it);
    ++counters_.closed_drops;
  }
}

void UsbfsEmulator::release(std::deque<Urb>& q) {
  for (Urb& u : q) {
    umockdev_ioctl_data_unref(u.data);
    if (u.file != nullptr) g_object_unref(u.file);
  }
  q.clear();
}

void UsbfsEmulator::failIsoPackets(const Urb& u, int status) {
  usbdevfs_iso_packet_desc* desc = u.isoPackets();
  for (int i = 0; i < u.urb()->number_of_packets; ++i) {
    desc[i].actual_length = 0;
    desc[i].status = static_cast<unsigned int>(status);
  }
}

void UsbfsEmulator::resetBase() {
  release(done_);
  present_ = true;
  streaming_ = false;
  stalled_ = false;
  counters_ = UsbfsCounters{};
}

int UsbfsEmulator::handleIoctlThunk(UMockdevIoctlBase*, UMockdevIoctlClient* client, void* self) {
  return static_cast<UsbfsEmulator*>(self)->handleIoctl(client) ? TRUE : FALSE;
}

void UsbfsEmulator::completeReap(UMockdevIoctlClient* client, UMockdevIoctlData* arg, Urb& u) {
  if (u.fail_packets != 0) failIsoPackets(u, u.fail_packets);
  usbdevfs_urb* urb = u.urb();
  urb->status = u.status;
  urb->actual_length = u.actual;
  UMockdevIoctlData* ptr = umockdev_ioctl_data_resolve(arg, 0, sizeof(void*), nullptr);
  umockdev_ioctl_data_set_ptr(ptr, 0, u.data);
  umockdev_ioctl_client_complete(client, 0, 0);
  umockdev_ioctl_data_unref(ptr);
  umockdev_ioctl_data_unref(u.data);
  if (u.file != nullptr) g_object_unref(u.file);
}

bool UsbfsEmulator::handleIoctl(UMockdevIoctlClient* client) {
  const unsigned long request = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  std::lock_guard<std::mutex> lock(mutex_);
  caller_ = client;
  dropClosed(done_);
  onDropClosed();
  auto gone = [&] {
    umockdev_ioctl_client_complete(client, -1, ENODEV);
    return true;
  };
  switch (request) {
    case USBDEVFS_GET_CAPABILITIES: {
      if (!present_) return gone();
      UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(uint32_t), nullptr);
      const uint32_t caps = USBDEVFS_CAP_NO_PACKET_SIZE_LIM | USBDEVFS_CAP_REAP_AFTER_DISCONNECT;
      std::memcpy(d->data, &caps, sizeof caps);
      umockdev_ioctl_client_complete(client, 0, 0);
      umockdev_ioctl_data_unref(d);
      return true;
    }
    case USBDEVFS_CLAIMINTERFACE:
    case USBDEVFS_RELEASEINTERFACE:
    case USBDEVFS_CLEAR_HALT:
    case USBDEVFS_RESETEP:
      if (!present_) return gone();
      if (request == USBDEVFS_CLAIMINTERFACE) ++counters_.claims;
      if (request == USBDEVFS_CLEAR_HALT) ++counters_.clear_halts;
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    case USBDEVFS_SETINTERFACE: {
      if (!hasAltSettings()) return false;
      if (!present_) return gone();
      UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_setinterface), nullptr);
      usbdevfs_setinterface si{};
      std::memcpy(&si, d->data, sizeof si);
      umockdev_ioctl_data_unref(d);
      if (!onSetInterface(si)) {
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return true;
      }
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    }
    case USBDEVFS_RESET:
      if (!present_) return gone();
      ++counters_.port_resets;
      streaming_ = false;
      stalled_ = false;
      onPortReset();
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    case USBDEVFS_SUBMITURB: {
      if (!present_) return gone();
      Urb u;
      u.data = umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_urb), nullptr);
      if (u.data == nullptr) {
        umockdev_ioctl_client_complete(client, -1, EFAULT);
        return true;
      }
      u.file = static_cast<UMockdevIoctlClient*>(g_object_ref(client));
      if (!onSubmit(u)) {
        umockdev_ioctl_data_unref(u.data);
        g_object_unref(u.file);
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return true;
      }
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    }
    case USBDEVFS_REAPURB:
    case USBDEVFS_REAPURBNDELAY: {
      Urb u;
      for (auto it = done_.begin(); it != done_.end(); ++it) {
        if (!owned(*it)) continue;  // another file's (closed, its drop not yet seen)
        u = *it;
        done_.erase(it);
        if (u.status == -ESHUTDOWN) ++counters_.unplugged_reaps;
        completeReap(client, arg, u);
        return true;
      }
      if (present_ && reapPending(u)) {
        completeReap(client, arg, u);
        return true;
      }
      if (!present_) ++counters_.unplugged_reaps;
      umockdev_ioctl_client_complete(client, -1, present_ ? EAGAIN : ENODEV);
      return true;
    }
    case USBDEVFS_DISCARDURB: {
      const unsigned long addr = reinterpret_cast<unsigned long>(*reinterpret_cast<void**>(arg->data));
      if (onDiscard(addr) == Discard::NotFound) {
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return true;
      }
      umockdev_ioctl_client_complete(client, 0, 0);
      return true;
    }
    default: return false;  // unknown to this device: umockdev answers ENOTTY
  }
}

std::string UsbfsEmulator::sysfsRecord(uint32_t speed_mbps, const std::string& descriptors_hex) {
  return "P: /devices/usb1\n"
         "N: bus/usb/001/001\n"
         "E: SUBSYSTEM=usb\n"
         "E: DRIVER=usb\n"
         "E: BUSNUM=001\n"
         "E: DEVNUM=001\n"
         "E: DEVNAME=/dev/bus/usb/001/001\n"
         "E: DEVTYPE=usb_device\n"
         "A: bConfigurationValue=1\\n\n"
         "A: busnum=1\\n\n"
         "A: devnum=1\\n\n"
         "A: speed=" +
         std::to_string(speed_mbps) + "\\n\nH: descriptors=" + descriptors_hex + "\n";
}

}  // namespace emu
