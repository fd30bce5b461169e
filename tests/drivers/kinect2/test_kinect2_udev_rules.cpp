// The package's udev rules (firmware/dist/60-backreach.rules) give the service's group the Kinect v2 under
// each of its product ids, the same ids the driver enumerates: a sensor the driver would open but the rules
// leave to root is a kiosk that finds no camera when it runs as its own user.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/kinect2/kinect2_camera.hpp"

namespace {

const std::string kRules = std::string(BACKREACH_SOURCE_DIR) + "/firmware/dist/60-backreach.rules";

// The value of `key=="..."` (ATTR or ATTRS form) on a rule line; empty when absent.
std::string matchValue(const std::string& line, const std::string& attr) {
  for (const char* form : {"ATTR{", "ATTRS{"}) {
    const std::string key = std::string(form) + attr + "}==\"";
    const std::size_t at = line.find(key);
    if (at == std::string::npos) continue;
    const std::size_t from = at + key.size();
    const std::size_t to = line.find('"', from);
    if (to != std::string::npos) return line.substr(from, to - from);
  }
  return "";
}

struct KinectRule {
  std::string line;
  std::set<uint16_t> products;
};

// Every rule line for vendor 045e with the product ids it matches (udev's '|' alternatives).
std::vector<KinectRule> kinectRules(std::istream& in) {
  std::vector<KinectRule> rules;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (matchValue(line, "idVendor") != "045e") continue;
    KinectRule r{line, {}};
    std::stringstream alternatives(matchValue(line, "idProduct"));
    std::string id;
    while (std::getline(alternatives, id, '|')) {
      unsigned v = 0;
      char tail = 0;
      if (std::sscanf(id.c_str(), "%4x%c", &v, &tail) == 1 && id.size() == 4) r.products.insert(uint16_t(v));
      else ADD_FAILURE() << "not a 4-digit product id: '" << id << "' in: " << line;
    }
    rules.push_back(r);
  }
  return rules;
}

TEST(Kinect2UdevRules, NameEveryProductIdForTheServiceGroup) {
  std::ifstream in(kRules);
  ASSERT_TRUE(in.good()) << "cannot read " << kRules;
  const std::vector<KinectRule> rules = kinectRules(in);
  ASSERT_FALSE(rules.empty()) << "no rule for vendor 045e in " << kRules;
  std::set<uint16_t> granted;
  for (const KinectRule& r : rules) {
    // Each such rule is for the USB device node and gives it to the service's group.
    EXPECT_NE(r.line.find("SUBSYSTEM==\"usb\""), std::string::npos) << r.line;
    EXPECT_NE(r.line.find("GROUP=\"backreach\""), std::string::npos) << r.line;
    EXPECT_NE(r.line.find("MODE=\"0660\""), std::string::npos) << r.line;
    granted.insert(r.products.begin(), r.products.end());
  }
  // The three ids the sensor is known under.
  for (uint16_t pid : {uint16_t{0x02c4}, uint16_t{0x02d8}, uint16_t{0x02d9}})
    EXPECT_EQ(granted.count(pid), 1u) << "045e:" << std::hex << pid << " not in " << kRules;
  // And exactly the ids the driver enumerates.
  const std::set<uint16_t> driver(std::begin(kinect2::kProductIds), std::end(kinect2::kProductIds));
  EXPECT_EQ(granted, driver);
}

// The parser itself: a rule line with one id missing is seen as missing it.
TEST(Kinect2UdevRules, AMissingIdIsSeen) {
  std::istringstream in(
      "# comment ATTR{idVendor}==\"045e\"\n"
      "SUBSYSTEM==\"usb\", ATTRS{idVendor}==\"045e\", ATTRS{idProduct}==\"02c4|02d9\", GROUP=\"backreach\"\n"
      "SUBSYSTEM==\"usb\", ATTR{idVendor}==\"8086\", ATTR{idProduct}==\"02d8\"\n");
  const std::vector<KinectRule> rules = kinectRules(in);
  ASSERT_EQ(rules.size(), 1u);
  EXPECT_EQ(rules[0].products, (std::set<uint16_t>{0x02c4, 0x02d9}));
}

}  // namespace
