// The configuration's schema: one table (config_file.cpp, kSchema) of every key, its section, type, range,
// unit and one line of documentation. The same table drives the parse (unknown tables and keys, "did you
// mean", the typed reads with their ranges), `backreach config show` (writeConfig prints the table's keys
// in its order) and the test that CONFIG.md documents every key and no other.
//
// Adding a key: one line in kSchema (config_file.cpp), e.g.
//   FW_KEY("tof", "driver", Choice, 0, 0, "", kTofDrivers, tof_driver, "the kiosk's ToF camera driver"),
// after the field exists in ConfigValues (or the board's configuration), and its row in CONFIG.md.
#pragma once

#include <cstdint>

namespace fw::config {

//! How a key's value is written in the file, read and checked.
enum class KeyType : uint8_t {
  Bool,          //!< true | false
  Int,           //!< an integer in [lo, hi]
  Hex,           //!< an integer in [lo, hi], written back in hex (USB ids)
  Number,        //!< an integer or a float in [lo, hi]
  Seconds,       //!< a number of seconds in [lo, hi], held in nanoseconds
  String,        //!< at most hi characters
  Path,          //!< a path or device, at most the buffer's capacity; "" for none
  Choice,        //!< one of names
  Vec3,          //!< [x, y, z], each finite and in [-hi, hi]
  PosePosition,  //!< a pose's position_m [x, y, z], each in [-hi, hi]
  PoseRotation,  //!< a pose's rotation_deg [rx, ry, rz], each in [-hi, hi]
};
const char* keyTypeName(KeyType t);

//! One key of the schema, as documented (the binding to its field stays inside config_file.cpp).
struct KeyInfo {
  const char* section;  //!< "pipeline", "camera.pose", ...
  const char* key;
  KeyType type;
  double lo, hi;             //!< the range (Vec3 and poses: each element in [-hi, hi]; String: hi characters)
  const char* unit;          //!< as the errors name it ("" for none)
  const char* const* names;  //!< Choice: the allowed values
  uint32_t n_names;
  const char* doc;  //!< one line
};

//! The schema's keys, in file order (the order `config show` prints them).
uint32_t schemaKeyCount();
const KeyInfo& schemaKey(uint32_t i);

}  // namespace fw::config
