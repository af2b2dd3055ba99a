// config/scooter.dbc and the codec must describe the same frames: this test parses the DBC
// file and checks, for every signal, that bits placed per the DBC (start bit, length,
// little-endian, sign, factor, offset, unit) are exactly the bits the codec writes and reads.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "drivers/can_protocol.hpp"

namespace scooter::drivers {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct DbcSignal {
  int start = 0;
  int length = 0;
  bool little_endian = true;
  bool is_signed = false;
  double factor = 1.0;
  double offset = 0.0;
  double minimum = 0.0;
  double maximum = 0.0;
  std::string unit;
};

struct DbcMessage {
  uint32_t id = 0;
  int dlc = 0;
  std::map<std::string, DbcSignal> signals;
};

std::map<std::string, DbcMessage> load_dbc() {
  const char* root = std::getenv("SCOOTER_SOURCE_DIR");
  const std::string path = std::string(root != nullptr ? root : ".") + "/config/scooter.dbc";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::map<std::string, DbcMessage> messages;
  DbcMessage* current = nullptr;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::string where = path + ":" + std::to_string(number);
    unsigned id = 0;
    int dlc = 0;
    char name[64] = {};
    char sender[64] = {};
    if (line.rfind("BO_ ", 0) == 0) {
      // BO_ <id> <name>: <dlc> <sender>
      if (std::sscanf(line.c_str(), "BO_ %u %63[^:]: %d %63s", &id, name, &dlc, sender) != 4) {
        throw std::runtime_error(where + ": unparsable message");
      }
      current = &messages[name];
      current->id = id;
      current->dlc = dlc;
    } else if (line.rfind(" SG_ ", 0) == 0) {
      // SG_ <name> : <start>|<length>@<order><sign> (<factor>,<offset>) [<min>|<max>] "<unit>"
      DbcSignal s;
      char order = 0;
      char sign = 0;
      int consumed = 0;
      if (current == nullptr ||
          std::sscanf(line.c_str(), " SG_ %63s : %d|%d@%c%c (%lf,%lf) [%lf|%lf] %n", name, &s.start,
                      &s.length, &order, &sign, &s.factor, &s.offset, &s.minimum, &s.maximum,
                      &consumed) != 9 ||
          consumed == 0) {
        throw std::runtime_error(where + ": unparsable signal");
      }
      const size_t open = line.find('"', static_cast<size_t>(consumed));
      const size_t close = open == std::string::npos ? open : line.find('"', open + 1);
      if (close == std::string::npos) throw std::runtime_error(where + ": signal without unit");
      s.unit = line.substr(open + 1, close - open - 1);
      if ((order != '0' && order != '1') || (sign != '+' && sign != '-')) {
        throw std::runtime_error(where + ": bad byte order or sign");
      }
      s.little_endian = order == '1';
      s.is_signed = sign == '-';
      current->signals[name] = s;
    } else if (line.empty()) {
      current = nullptr;
    }
  }
  return messages;
}

// Little-endian (Intel) signal bits: start bit = LSB, counting bit 0 of byte 0 upward.
uint64_t frame_bits(const CanFrame& f) {
  uint64_t bits = 0;
  for (size_t i = 0; i < 8; ++i) bits |= static_cast<uint64_t>(f.data[i]) << (8 * i);
  return bits;
}

uint64_t signal_mask(const DbcSignal& s) {
  return (s.length == 64 ? ~0ULL : ((1ULL << s.length) - 1)) << s.start;
}

double dbc_decode(const DbcSignal& s, const CanFrame& f) {
  const uint64_t raw = (frame_bits(f) & signal_mask(s)) >> s.start;
  int64_t value = static_cast<int64_t>(raw);
  if (s.is_signed && ((raw >> (s.length - 1)) & 1U) != 0) value -= int64_t{1} << s.length;
  return static_cast<double>(value) * s.factor + s.offset;
}

void dbc_encode(const DbcSignal& s, double physical, CanFrame& f) {
  const auto raw = static_cast<int64_t>(std::llround((physical - s.offset) / s.factor));
  uint64_t bits = frame_bits(f) & ~signal_mask(s);
  bits |= (static_cast<uint64_t>(raw) << s.start) & signal_mask(s);
  for (size_t i = 0; i < 8; ++i) f.data[i] = static_cast<uint8_t>(bits >> (8 * i));
}

// SI value at the codec's API per DBC unit.
double si_per_unit(const std::string& unit) {
  if (unit == "deg" || unit == "deg/s") return kDeg;
  if (unit.empty() || unit == "m" || unit == "m/s") return 1.0;
  ADD_FAILURE() << "unit '" << unit << "' has no conversion in this test";
  return 1.0;
}

// How the codec exposes one DBC signal: encode a message with the field at an SI value,
// and read the field back from a frame.
struct CodecSignal {
  std::string message;
  std::string signal;
  std::function<CanFrame(double)> encode;
  std::function<double(const CanFrame&)> decode;
};

template <typename M>
CodecSignal field(std::string message, std::string signal, uint32_t id,
                  std::function<void(M&, double)> set, std::function<double(const M&)> get,
                  std::function<M(const CanFrame&)> decoder) {
  return {std::move(message), std::move(signal),
          [id, set](double v) {
            M m{};
            set(m, v);
            return encode(m, id, 0);
          },
          [get, decoder](const CanFrame& f) { return get(decoder(f)); }};
}

std::vector<CodecSignal> codec_signals() {
  const CanIds ids;
  auto odo = [](const CanFrame& f) { return decode_odometry(f); };
  auto head = [](const CanFrame& f) { return decode_head_state(f); };
  auto drive = [](const CanFrame& f) { return decode_drive_command(f); };
  auto hcmd = [](const CanFrame& f) { return decode_head_command(f); };
  auto beat = [](const CanFrame& f) { return decode_heartbeat(f).value_or(Heartbeat{}); };
  using O = Odometry;
  using H = HeadState;
  using D = DriveCommand;
  using C = HeadCommand;
  using B = Heartbeat;
  return {
      field<O>(
          "ODOMETRY", "FrontWheelTravel", ids.odometry, [](O& m, double v) { m.travel_m = v; },
          [](const O& m) { return m.travel_m; }, odo),
      field<O>(
          "ODOMETRY", "SteeringAngle", ids.odometry, [](O& m, double v) { m.steering_rad = v; },
          [](const O& m) { return m.steering_rad; }, odo),
      field<O>(
          "ODOMETRY", "Manual", ids.odometry, [](O& m, double v) { m.manual = v != 0; },
          [](const O& m) { return m.manual ? 1.0 : 0.0; }, odo),
      field<O>(
          "ODOMETRY", "DriveEnabled", ids.odometry,
          [](O& m, double v) { m.drive_enabled = v != 0; },
          [](const O& m) { return m.drive_enabled ? 1.0 : 0.0; }, odo),
      field<O>(
          "ODOMETRY", "Brake", ids.odometry, [](O& m, double v) { m.brake = v != 0; },
          [](const O& m) { return m.brake ? 1.0 : 0.0; }, odo),
      field<O>(
          "ODOMETRY", "EcuFault", ids.odometry, [](O& m, double v) { m.ecu_fault = v != 0; },
          [](const O& m) { return m.ecu_fault ? 1.0 : 0.0; }, odo),
      field<H>(
          "HEAD_STATE", "PanAngle", ids.head_state, [](H& m, double v) { m.pan_rad = v; },
          [](const H& m) { return m.pan_rad; }, head),
      field<H>(
          "HEAD_STATE", "PanRate", ids.head_state, [](H& m, double v) { m.pan_rate_rad_s = v; },
          [](const H& m) { return m.pan_rate_rad_s; }, head),
      field<H>(
          "HEAD_STATE", "Moving", ids.head_state, [](H& m, double v) { m.moving = v != 0; },
          [](const H& m) { return m.moving ? 1.0 : 0.0; }, head),
      field<H>(
          "HEAD_STATE", "Fault", ids.head_state, [](H& m, double v) { m.fault = v != 0; },
          [](const H& m) { return m.fault ? 1.0 : 0.0; }, head),
      field<H>(
          "HEAD_STATE", "AtLimit", ids.head_state, [](H& m, double v) { m.at_limit = v != 0; },
          [](const H& m) { return m.at_limit ? 1.0 : 0.0; }, head),
      field<D>(
          "DRIVE_COMMAND", "Speed", ids.drive_command, [](D& m, double v) { m.speed_m_s = v; },
          [](const D& m) { return m.speed_m_s; }, drive),
      field<D>(
          "DRIVE_COMMAND", "SteeringAngle", ids.drive_command,
          [](D& m, double v) { m.steering_rad = v; }, [](const D& m) { return m.steering_rad; },
          drive),
      field<D>(
          "DRIVE_COMMAND", "Enable", ids.drive_command, [](D& m, double v) { m.enable = v != 0; },
          [](const D& m) { return m.enable ? 1.0 : 0.0; }, drive),
      field<D>(
          "DRIVE_COMMAND", "Brake", ids.drive_command, [](D& m, double v) { m.brake = v != 0; },
          [](const D& m) { return m.brake ? 1.0 : 0.0; }, drive),
      field<C>(
          "HEAD_COMMAND", "TargetPan", ids.head_command,
          [](C& m, double v) { m.target_pan_rad = v; }, [](const C& m) { return m.target_pan_rad; },
          hcmd),
      field<C>(
          "HEAD_COMMAND", "MaxRate", ids.head_command, [](C& m, double v) { m.max_rate_rad_s = v; },
          [](const C& m) { return m.max_rate_rad_s; }, hcmd),
      field<B>(
          "HEARTBEAT", "Mode", ids.heartbeat,
          [](B& m, double v) { m.mode = static_cast<HeartbeatMode>(v); },
          [](const B& m) { return static_cast<double>(m.mode); }, beat),
      field<B>(
          "HEARTBEAT", "FaultBits", ids.heartbeat,
          [](B& m, double v) { m.fault_bits = static_cast<uint8_t>(v); },
          [](const B& m) { return static_cast<double>(m.fault_bits); }, beat),
      field<B>(
          "HEARTBEAT", "DeadlineMisses", ids.heartbeat,
          [](B& m, double v) { m.deadline_misses = static_cast<uint32_t>(v); },
          [](const B& m) { return static_cast<double>(m.deadline_misses); }, beat),
  };
}

class CanDbc : public ::testing::Test {
 protected:
  void SetUp() override { dbc_ = load_dbc(); }
  std::map<std::string, DbcMessage> dbc_;
};

TEST_F(CanDbc, DescribesTheFiveFramesWithTheDefaultIdsAndDlcEight) {
  const CanIds ids;
  const std::map<std::string, uint32_t> expected = {{"ODOMETRY", ids.odometry},
                                                    {"HEAD_STATE", ids.head_state},
                                                    {"DRIVE_COMMAND", ids.drive_command},
                                                    {"HEAD_COMMAND", ids.head_command},
                                                    {"HEARTBEAT", ids.heartbeat}};
  ASSERT_EQ(dbc_.size(), expected.size());
  for (const auto& [name, id] : expected) {
    ASSERT_TRUE(dbc_.count(name)) << name;
    EXPECT_EQ(dbc_[name].id, id) << name;
    EXPECT_EQ(dbc_[name].dlc, 8) << name;
  }
}

TEST_F(CanDbc, EveryCodecFieldHasADbcSignalAndEveryDbcSignalACodecField) {
  std::set<std::pair<std::string, std::string>> from_codec;
  for (const auto& s : codec_signals()) from_codec.insert({s.message, s.signal});
  for (const auto& [message, m] : dbc_) {
    from_codec.insert({message, "AliveCounter"});
    from_codec.insert({message, "Crc"});
  }
  std::set<std::pair<std::string, std::string>> from_dbc;
  for (const auto& [message, m] : dbc_) {
    for (const auto& [signal, s] : m.signals) {
      from_dbc.insert({message, signal});
      EXPECT_TRUE(s.little_endian) << message << "." << signal << " must be @1 (little-endian)";
    }
  }
  EXPECT_EQ(from_codec, from_dbc);
}

TEST_F(CanDbc, CodecEncodingDecodesPerTheDbcAndBackForEverySignal) {
  for (const auto& c : codec_signals()) {
    SCOPED_TRACE(c.message + "." + c.signal);
    const DbcMessage& message = dbc_.at(c.message);
    const DbcSignal& s = message.signals.at(c.signal);
    const double to_si = si_per_unit(s.unit);
    const uint64_t zero_bits = frame_bits(c.encode(0.0)) & ~signal_mask(s);
    // Minimum, maximum and a value in between, as physical values in the DBC's unit.
    const double mid =
        std::round((s.minimum + 0.37 * (s.maximum - s.minimum)) / s.factor) * s.factor;
    for (const double physical : {s.minimum, s.maximum, mid}) {
      SCOPED_TRACE(physical);
      const CanFrame f = c.encode(physical * to_si);
      EXPECT_NEAR(dbc_decode(s, f), physical, s.factor * 0.51);
      // The codec wrote this field's bits only inside the DBC signal (and counter, CRC).
      const DbcSignal& crc = message.signals.at("Crc");
      const DbcSignal& counter = message.signals.at("AliveCounter");
      const uint64_t outside = ~(signal_mask(s) | signal_mask(crc) | signal_mask(counter));
      EXPECT_EQ(frame_bits(f) & outside, zero_bits & outside);
      // Bits placed per the DBC decode with the codec to the same value.
      CanFrame g = encode(Heartbeat{}, message.id, 0);
      g.data = {};
      dbc_encode(s, physical, g);
      EXPECT_NEAR(c.decode(g), physical * to_si, s.factor * to_si * 0.51);
    }
    // Scale: one raw step of the DBC is one step of the codec.
    CanFrame one{};
    one.dlc = 8;
    dbc_encode(s, s.offset + s.factor, one);
    EXPECT_NEAR(c.decode(one), s.factor * to_si, s.factor * to_si * 1e-6);
  }
}

TEST_F(CanDbc, CounterAndCrcSignalsMatchTheCodec) {
  CanEncoder encoder;
  for (int i = 0; i < 20; ++i) {
    for (const CanFrame& f : {encoder(Odometry{}), encoder(HeadState{}), encoder(DriveCommand{}),
                              encoder(HeadCommand{}), encoder(Heartbeat{})}) {
      const auto it = std::find_if(dbc_.begin(), dbc_.end(),
                                   [&](const auto& m) { return m.second.id == f.id; });
      ASSERT_NE(it, dbc_.end());
      EXPECT_EQ(dbc_decode(it->second.signals.at("AliveCounter"), f), i % 16);
      EXPECT_EQ(dbc_decode(it->second.signals.at("Crc"), f), frame_crc(f.id, f.data));
    }
  }
}

}  // namespace
}  // namespace scooter::drivers
