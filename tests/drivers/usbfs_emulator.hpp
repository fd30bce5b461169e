// The base of the emulated USB devices of the tests (the USB ToF module, the Kinect v2): a umockdev ioctl
// handler behind /dev/bus/usb/001/001 that answers libusb's Linux usbfs requests, so that the real drivers
// and the real libusb run against it unchanged. The process must run with umockdev's preload
// (umockdev-wrapper, or LD_PRELOAD of libumockdev-preload.so.0); create the emulator before libusb_init so
// that enumeration sees the device.
//
// The base holds what every usbfs device has: the testbed and its sysfs record, the URBs completed and
// waiting to be reaped, plug and unplug (with or without the kernel's uevents), the port reset, discards,
// and counters for pending faults. A device puts its protocol on top: what a submitted URB means, which
// pending URB it completes at a reap, what a reset, an unplug and a replug do to its state.
//
// Threads: the handler thread calls the hooks with mutex_ held; the test's thread takes mutex_ in the
// device's public methods. usbfs requests the device does not know are left unhandled: umockdev fails them.
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>

typedef struct _UMockdevTestbed UMockdevTestbed;
typedef struct _UMockdevIoctlBase UMockdevIoctlBase;
typedef struct _UMockdevIoctlClient UMockdevIoctlClient;
typedef struct _UMockdevIoctlData UMockdevIoctlData;
struct usbdevfs_urb;
struct usbdevfs_iso_packet_desc;
struct usbdevfs_setinterface;

namespace emu {

//! A fault requested from the test's thread, taken by the handler thread at the point it applies.
class PendingFault {
 public:
  void add(uint32_t n = 1) { n_.fetch_add(n); }
  //! One request taken (false: none pending).
  bool take() {
    uint32_t v = n_.load();
    while (v > 0 && !n_.compare_exchange_weak(v, v - 1)) {
    }
    return v > 0;
  }
  //! Every request taken at once (for faults that add up, such as a count of bytes).
  uint32_t takeAll() { return n_.exchange(0); }
  void clear() { n_ = 0; }

 private:
  std::atomic<uint32_t> n_{0};
};

//! A submitted URB (the resolved usbdevfs_urb, a reference held until it is reaped or released), and the
//! open file (umockdev's client connection) that submitted it, also referenced: only that file reaps or
//! discards it, and a file's URBs go when it is closed, as the kernel kills them on close. (A closed file's
//! URB handed to the next file's reap made umockdev write the answer through the closed connection: the
//! reap never returned.)
struct Urb {
  UMockdevIoctlData* data = nullptr;
  UMockdevIoctlClient* file = nullptr;
  int status = 0;
  int actual = 0;
  int fail_packets = 0;  //!< non-zero: every isochronous packet gets this status when it is reaped
  usbdevfs_urb* urb() const;
  unsigned long clientAddr() const;  //!< the URB's address in the client (the key of a discard)
  //! The isochronous packet descriptors, after the URB in the client's memory (same process: written in place).
  usbdevfs_iso_packet_desc* isoPackets() const;
};

//! What the base counts, for the devices' statistics.
struct UsbfsCounters {
  uint64_t claims = 0, clear_halts = 0, port_resets = 0;
  uint64_t unplugged_reaps = 0;  //!< reaps that told the driver the device is gone (an URB ended -ESHUTDOWN, or ENODEV)
  uint64_t closed_drops = 0;     //!< URBs dropped because the file that submitted them was closed first
};

class UsbfsEmulator {
 public:
  UsbfsEmulator(const UsbfsEmulator&) = delete;
  UsbfsEmulator& operator=(const UsbfsEmulator&) = delete;

  //! False when the testbed or the handler could not be set up (the reason is in error()).
  bool ok() const { return ok_; }
  const char* error() const { return error_; }

  //! The device vanishes: URBs in flight complete with -ESHUTDOWN, every later request fails with ENODEV
  //! (no uevent: only the transfers see it).
  void unplug();
  //! The device is back (stream stopped, the device's state at its defaults).
  void replug();
  //! unplug() with the kernel's "remove" uevent (libusb's hotplug monitor sees it through umockdev's netlink
  //! emulation); with RemoveRecord::Yes the sysfs record goes too.
  void unplugAndRemove();
  //! replug() with the "add" uevent (the sysfs record added back when it was removed): a hotplug arrival.
  void replugAndAdd();
  //! The stream stops completing URBs (they stay pending) until a port reset or a stream start.
  void stall();

  //! The sysfs record libusb enumerates for the one device, bus 1 address 1 (umockdev's record format):
  //! its speed in Mbit/s and its descriptors (device, configuration, interfaces, endpoints) in hex.
  static std::string sysfsRecord(uint32_t speed_mbps, const std::string& descriptors_hex);

 protected:
  enum class RemoveRecord { No, Yes };
  explicit UsbfsEmulator(RemoveRecord remove_record) : remove_record_(remove_record) {}
  virtual ~UsbfsEmulator();

  //! Creates the testbed, attaches the handler and adds the device's sysfs record (sets ok() or error()).
  void attach(const std::string& sysfs_record);
  //! The handler detached (no hook is called afterwards): the device's destructor calls it first.
  void detach();
  //! The device's sysfs record replaced by `sysfs_record` (removed, then added): what a later enumeration
  //! (a new libusb context) reads, e.g. other descriptors. False (the reason on stderr) when it failed.
  bool replaceRecord(const std::string& sysfs_record);
  int64_t nowNs() const;

  // ---- The device's protocol (every hook with mutex_ held) ---------------------------------------------
  //! A submitted URB: false refuses it (EINVAL, the reference dropped by the base). An accepted URB goes to
  //! done_ (answered at once) or to one of the device's queues.
  virtual bool onSubmit(Urb& u) = 0;
  //! At a reap with nothing in done_ and the device present: a pending URB completed now, taken off its queue.
  virtual bool reapPending(Urb& out) = 0;
  enum class Discard { NotFound, Ended, Ignored };
  //! A discard of the URB at `client_addr`: Ended moves it to done_ (status -ENOENT); Ignored accepts the
  //! request and never completes the URB.
  virtual Discard onDiscard(unsigned long client_addr) = 0;
  //! Port reset (the base has stopped the stream already).
  virtual void onPortReset() {}
  //! Unplug: every pending URB ended (endAll), the stream's state cleared.
  virtual void onUnplug() = 0;
  //! Replug: the device's state at its defaults.
  virtual void onReplug() {}
  //! Before each request: the URBs of closed files dropped from the device's queues (dropClosed(q) on each).
  virtual void onDropClosed() {}
  //! SET_INTERFACE: false refuses it (EINVAL). Not overridden: the request is unknown to the device.
  virtual bool hasAltSettings() const { return false; }
  virtual bool onSetInterface(const usbdevfs_setinterface&) { return false; }

  // ---- Helpers for the device ----------------------------------------------------------------------------
  //! Every URB of `q` to done_ with `status`, nothing transferred (isochronous packets: when reaped).
  void endAll(std::deque<Urb>& q, int status);
  //! The URB of `q` at `client_addr` submitted by the file of the request being handled, taken off it
  //! (false: not there).
  bool take(std::deque<Urb>& q, unsigned long client_addr, Urb& out);
  //! True when `u` was submitted by the file of the request being handled (the only one that may reap it:
  //! a pending URB is filled only for its own file).
  bool owned(const Urb& u) const { return u.file == caller_; }
  //! The oldest URB of `q` that is owned().
  std::deque<Urb>::iterator firstOwned(std::deque<Urb>& q) {
    auto it = q.begin();
    while (it != q.end() && !owned(*it)) ++it;
    return it;
  }
  //! The URBs of `q` whose file was closed, released (counted in closed_drops).
  void dropClosed(std::deque<Urb>& q);
  //! Every reference of `q` dropped (URBs that must never be filled: their client may be gone).
  static void release(std::deque<Urb>& q);
  //! The isochronous packets of an URB all failed with `status`.
  static void failIsoPackets(const Urb& u, int status);
  //! Back to a plugged, idle device with no URB held and the base's counters at 0 (between tests).
  void resetBase();

  mutable std::mutex mutex_;  // everything below and the device's state: handler thread vs. test's thread
  bool present_ = true;
  bool streaming_ = false;
  bool stalled_ = false;
  std::deque<Urb> done_;                   // completed (answered, discarded, unplugged), reaped first
  UMockdevIoctlClient* caller_ = nullptr;  // the file of the request being handled
  UsbfsCounters counters_{};
  char error_[160] = {};

 private:
  static int handleIoctlThunk(UMockdevIoctlBase* handler, UMockdevIoctlClient* client, void* self);
  bool handleIoctl(UMockdevIoctlClient* client);
  void completeReap(UMockdevIoctlClient* client, UMockdevIoctlData* arg, Urb& u);

  const RemoveRecord remove_record_;
  std::string record_;
  bool ok_ = false;
  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
};

}  // namespace emu
