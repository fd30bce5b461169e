// The Kinect v2 command transactions on the bulk endpoints (OUT 0x02, IN 0x81), and the start-up sequence
// that brings the depth sensor up. No USB library: the transport is a BulkPipe (libusb in the driver, a
// script in the tests).
//
// A transaction: the command (magic, sequence, longest answer accepted, command id, parameters) goes out;
// for a command with an answer, the answer comes in, then a 16-byte completion (its own magic and the
// command's sequence). Every transfer has a timeout; a failed transaction is retried, with a fresh
// sequence number, up to the policy's budget; a start-up step that runs out of it names itself.
#pragma once

#include <cstddef>
#include <cstdint>

#include "drivers/kinect2/kinect2_format.hpp"
#include "firmware/base/status.hpp"

namespace kinect2 {

inline constexpr uint8_t kCommandOutEndpoint = 0x02;
inline constexpr uint8_t kCommandInEndpoint = 0x81;
inline constexpr uint8_t kDepthIsoEndpoint = 0x84;
inline constexpr uint32_t kCommandMagic = 0x06022009u;
inline constexpr uint32_t kCompletionMagic = 0x0A6FE000u;
inline constexpr std::size_t kCompletionBytes = 16;
inline constexpr std::size_t kCommandHeaderBytes = 20;
inline constexpr int kMaxCommandParams = 4;

enum CommandId : uint32_t {
  kCmdReadFirmwareVersions = 0x02,
  kCmdInitStreams = 0x09,
  kCmdStop = 0x0A,
  kCmdReadStatus = 0x16,
  kCmdReadDataPage = 0x22,
  kCmdSetStreaming = 0x2B,
  kCmdSetMode = 0x4B,
};
//! Pages of the read-data-page command.
enum DataPage : uint32_t { kPageSerial = 0x01, kPageP0Tables = 0x02, kPageDepthParams = 0x03 };

//! Writes a command into `out` (at least kCommandHeaderBytes + 4 * nparams); returns its length.
std::size_t encodeCommand(uint32_t sequence, uint32_t command, uint32_t max_answer, const uint32_t* params, int nparams,
                          uint8_t* out);
//! True when `p` is a completion (kCompletionBytes, the completion magic); `sequence_out` its sequence.
bool decodeCompletion(const uint8_t* p, std::size_t n, uint32_t& sequence_out);
//! Writes a completion for `sequence` (kCompletionBytes); the emulator uses it.
void encodeCompletion(uint32_t sequence, uint8_t* out);

//! The bulk endpoints as the transactions use them. Statuses: Timeout, Disconnected, IoError (a stall).
class BulkPipe {
 public:
  virtual ~BulkPipe() = default;
  virtual fw::Status bulkOut(const uint8_t* data, std::size_t len, uint32_t timeout_ms) = 0;
  virtual fw::Status bulkIn(uint8_t* data, std::size_t cap, std::size_t& got, uint32_t timeout_ms) = 0;
};

struct CommandPolicy {
  uint32_t timeout_ms = 1000;  //!< per transfer
  uint32_t attempts = 3;       //!< per transaction (first try and retries)
};

struct CommandCounters {
  uint64_t transactions = 0;  //!< transactions that completed
  uint64_t attempts = 0;
  uint64_t timeouts = 0;
  uint64_t bad_answers = 0;  //!< short answer, missing or mismatched completion
};

class CommandChannel {
 public:
  CommandChannel(BulkPipe& pipe, CommandPolicy policy) : pipe_(pipe), policy_(policy) {}
  //! One transaction, retried within the policy: `answer` (capacity `cap`) receives up to `max_answer`
  //! bytes, at least `min_answer`. Disconnected is never retried.
  [[nodiscard]] fw::Status execute(uint32_t command, const uint32_t* params, int nparams, uint32_t max_answer,
                                   uint32_t min_answer, uint8_t* answer, std::size_t cap, std::size_t& got);
  const CommandCounters& counters() const { return c_; }

 private:
  fw::Status once(uint32_t command, const uint32_t* params, int nparams, uint32_t max_answer, uint32_t min_answer,
                  uint8_t* answer, std::size_t cap, std::size_t& got);
  BulkPipe& pipe_;
  CommandPolicy policy_;
  uint32_t sequence_ = 0;
  CommandCounters c_{};
};

//! The start-up steps, in order: the USB 3 link settings (usb3_link.hpp), then the command transactions.
enum class StartStep : uint8_t {
  None,
  IsochDelay,
  SetSel,
  DepthIdle,
  U1Enable,
  U2Enable,
  FunctionSuspend,
  FunctionResume,
  FirmwareVersion,
  Serial,
  DepthParams,
  P0Tables,
  InitStreams,
  StartStream
};
const char* startStepName(StartStep s);

struct StartupInfo {
  char serial[32] = {};
  char firmware[24] = {};
  DepthParams params{};
  std::size_t p0_bytes = 0;
  StartStep failed = StartStep::None;  //!< the step that ran out of its retry budget
  fw::Status failed_status = fw::Status::Ok;
};

//! Runs the start-up sequence: firmware version, serial, depth parameters, P0 tables (into `p0`, capacity
//! `p0_cap` >= kP0TablesBytes), stream initialisation, depth stream on. `scratch` (at least 4096 bytes)
//! holds the smaller answers. On failure `info.failed` names the step.
[[nodiscard]] fw::Status runStartup(CommandChannel& ch, uint8_t* p0, std::size_t p0_cap, uint8_t* scratch,
                                    std::size_t scratch_cap, StartupInfo& info);
//! Stops the depth stream (best effort, one attempt each).
void runStop(CommandChannel& ch, uint8_t* scratch, std::size_t scratch_cap);

//! The serial number from its answer (UTF-16LE, NUL-terminated or not); false when empty or not printable.
bool parseSerial(const uint8_t* p, std::size_t n, char* out, std::size_t out_cap);
//! The firmware version (major.minor.revision.build of the main subsystem, the fourth 16-byte record).
bool parseFirmwareVersion(const uint8_t* p, std::size_t n, char* out, std::size_t out_cap);

}  // namespace kinect2
