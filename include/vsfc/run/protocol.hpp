#pragma once
// vsfc bridge protocol v2 (docs/protocol.md): fixed-size little-endian UDP packets between the
// runner (host) and a bridge next to the arm's controller (or `vsfc plant`).
//
// Every packet: a 32-byte header, a type-specific payload, a CRC32 (IEEE 802.3) of both.
// Units are SI: rad, rad/s, N m, N, s; times in ns of the sender's CLOCK_MONOTONIC.
// Joint arrays always have kMaxJoints entries on the wire; a session uses the first `joints`
// (agreed in HELLO), and every entry beyond them must be zero (decode checks it).
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

namespace vsfc::proto {

constexpr uint32_t kMagic = 0x43465356;  // bytes 'V' 'S' 'F' 'C'
constexpr uint16_t kVersion = 2;
constexpr size_t kHeaderSize = 32;
constexpr size_t kMaxPacket = 512;  ///< the largest packet (STATE) is 404 bytes
/// Joint entries of every joint array on the wire (a session uses 1..kMaxJoints of them). A
/// constant of the protocol, not of the build: raising vsfc::kMaxDof must not change the wire.
constexpr int kMaxJoints = 12;
/// A session's joint array: entries [joints, kMaxJoints) are zero.
using JointArray = std::array<double, kMaxJoints>;

enum class Type : uint16_t {
  kHello = 1,      ///< host -> bridge: configuration hash, joint count, periods
  kHelloAck = 2,   ///< bridge -> host: accepted or not; the header carries the new session id
  kEnable = 3,     ///< host -> bridge: leave monitoring, accept commands from the next tick
  kEnableAck = 4,  ///< bridge -> host: the tick at which commands start to count
  kState = 5,      ///< bridge -> host: every position tick
  kCommand = 6,    ///< host -> bridge: the answer to one STATE
  kStop = 7,       ///< host -> bridge: hold position, then disable
  kStopAck = 8,
  kFault = 9,  ///< bridge -> host: the bridge stopped on its own (watchdog, fault)
};

/// STATE status bits.
enum Status : uint32_t {
  kMonitoring = 1u << 0,   ///< streaming, commands ignored, arm held
  kEnabled = 1u << 1,      ///< commands are applied
  kHolding = 1u << 2,      ///< holding position on its own (watchdog or STOP)
  kDisabled = 1u << 3,     ///< brakes on, drives off
  kWatchdog = 1u << 4,     ///< the bridge watchdog tripped
  kFtSaturated = 1u << 5,  ///< the force sensor is at its range
  kPeerFault = 1u << 6,    ///< the bridge has a fault of its own
};

/// FAULT reasons: why the bridge stopped on its own.
enum class FaultReason : uint32_t {
  kWatchdog = 1,    ///< no valid command for valid_for_ticks ticks
  kBadCommand = 2,  ///< a command not finite or beyond the arm's limits (rejected, not applied)
};

/// COMMAND modes.
enum class Mode : uint16_t {
  kHold = 0,      ///< hold the current position (bridge's own joint controller)
  kTorque = 1,    ///< tau, N m, held until the next tick
  kPosition = 2,  ///< q_d (rad) and qd_d (rad/s) tracked by the bridge's joint controller
};

struct Header {
  uint32_t magic = kMagic;
  uint16_t version = kVersion;
  Type type = Type::kState;
  uint32_t session = 0;
  uint32_t seq = 0;
  uint64_t send_time_ns = 0;
  uint16_t payload_len = 0;
};

struct Hello {
  uint64_t config_hash = 0;
  uint16_t joints = 0;   ///< the host's arm, 1..kMaxJoints; must equal the bridge's
  uint16_t divider = 6;  ///< position ticks per force tick
  /// The host's timeouts (its profile): it stops after this many ticks without a STATE ...
  uint16_t state_timeout_ticks = 0;
  /// ... and its commands are valid this many ticks: the bridge's watchdog. 0: not stated (the
  /// bridge applies its own).
  uint16_t command_valid_ticks = 0;
  uint64_t position_period_ns = 0;
};
/// Why a bridge refused a HELLO.
enum class Refusal : uint8_t {
  kNone = 0,
  kConfiguration = 1,  ///< configuration hash (joint count, periods, limits) or joint count
  kTimeouts = 2,       ///< command_valid_ticks above what the bridge allows
};
struct HelloAck {
  uint64_t config_hash = 0;  ///< the bridge's own
  uint8_t accepted = 0;
  Refusal reason = Refusal::kNone;
  uint16_t command_valid_ticks = 0;  ///< the largest watchdog the bridge allows
  uint16_t joints = 0;               ///< the bridge's arm (so a refusal can name both counts)
};
struct EnableAck {
  uint64_t enable_tick = 0;
};
struct State {
  uint64_t tick = 0;               ///< the bridge's position-tick counter: the clock
  uint32_t last_cmd_seq = 0;       ///< seq of the last COMMAND applied
  uint32_t status = 0;             ///< Status bits
  uint32_t ft_seq = 0;             ///< force-sample counter: a new sample when it changes
  uint32_t rtt_ns = 0;             ///< previous STATE sent -> its COMMAND received (0: none)
  JointArray q{};                  ///< rad
  JointArray qd{};                 ///< rad/s
  JointArray tau_applied{};        ///< N m
  std::array<double, 6> wrench{};  ///< sensor frame, N and N m, as the sensor delivers it
};
struct Command {
  uint32_t reply_to = 0;  ///< seq of the STATE this answers
  Mode mode = Mode::kHold;
  uint16_t valid_for_ticks = 3;  ///< expiry: after this many ticks without a new one, hold
  JointArray tau{};              ///< N m (TORQUE)
  JointArray q_d{};              ///< rad (POSITION)
  JointArray qd_d{};             ///< rad/s (POSITION)
};
struct Stop {
  uint32_t reason = 0;
};

/// A decoded packet: the header and the payload of its type.
struct Packet {
  Header h;
  Hello hello;
  HelloAck hello_ack;
  EnableAck enable_ack;
  State state;
  Command command;
  Stop stop;
};

enum class ParseError {
  kOk,
  kShort,
  kMagic,
  kVersion,
  kType,
  kLength,
  kCrc,
  kJointPadding,  ///< a joint entry beyond the session's joint count is not zero
};
const char* to_string(ParseError e);

/// Payload size of each type (bytes).
size_t payload_size(Type t);
/// Encodes a packet of type p.h.type into buf (>= kMaxPacket bytes); returns its size. The
/// header's payload_len is set from the type.
size_t encode(const Packet& p, uint8_t* buf);
/// Decodes and checks magic, version, type, length and CRC; never reads past len. In a STATE or
/// COMMAND every joint entry at index >= joints (the session's count, 1..kMaxJoints) must be
/// zero, else kJointPadding: a sender that fills them disagrees about the arm. The default
/// checks none (a receiver that has no session yet).
ParseError decode(const uint8_t* buf, size_t len, Packet& out, int joints = kMaxJoints);

/// The first f64 field of p's payload that is NaN or infinite ("wrench", index 3, 0-based in
/// 0..kMaxJoints-1), or nullptr when all are finite. Every field counts, also one the packet's mode
/// does not use: a sender that puts NaN anywhere is broken. Allocation-free (the host calls it in
/// its loop).
const char* first_non_finite(const Packet& p, int& index, double& value);

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320); crc32("123456789") = 0xCBF43926.
uint32_t crc32(const uint8_t* data, size_t len);

/// The largest forward jump of a sequence number (or of a STATE's tick) a receiver accepts. A
/// larger one is counted and dropped, never adopted: adopting it would make every later packet
/// look old. It exceeds every gap a session can survive: the timeouts are at most 1000 ticks
/// (run.state_timeout_ticks, run.command_valid_ticks) and monitoring waits at most 500 ticks.
constexpr uint32_t kMaxSeqJump = 1024;

/// Counters both ends keep about what they receive.
struct LinkCounters {
  long received = 0, sent = 0;
  long gaps = 0;        ///< sequence numbers never seen (lost or still to come)
  long duplicates = 0;  ///< the same seq again
  long reordered = 0;   ///< older than the newest seen (dropped: stale)
  long crc_failures = 0, malformed = 0, wrong_session = 0;
  long foreign = 0;  ///< from an address other than the session's peer (dropped unread)
  long jumps = 0;    ///< seq (or STATE tick) more than kMaxSeqJump ahead, or a tick not advancing
  long expired = 0;  ///< commands that arrived too late or answered an old state
  uint32_t last_seq = 0;
  bool any = false;
  /// Counts seq; returns false for a duplicate, an older packet or a jump beyond kMaxSeqJump
  /// (to be dropped).
  bool accept(uint32_t seq);
  std::string text() const;
};

/// The configuration hash both sides compare in HELLO: the protocol version, joint count,
/// periods, divider and the arm's limits, `joints` entries of tau_max (N m) and qd_max (rad/s)
/// each (FNV-1a 64 of a canonical text, docs/protocol.md), and the command mode the host sends
/// while running: TORQUE (`joint_position` false: the text of earlier revisions, unchanged) or
/// POSITION (`;command=position` appended).
uint64_t config_hash(int joints, uint64_t position_period_ns, int divider, const double* tau_max,
                     const double* qd_max, bool joint_position = false);

/// CLOCK_MONOTONIC now, ns.
uint64_t now_ns();
/// Sleeps until the CLOCK_MONOTONIC time t_ns (absolute: a schedule built on it does not drift).
void sleep_until(uint64_t t_ns);

/// host:port of udp://HOST:PORT; throws InputError naming the flag (when given) and the text,
/// and what is wrong with it (empty host or port, not IPv4, port out of range).
void parse_udp_url(const std::string& url, std::string& host, int& port,
                   const std::string& flag = "");

/// An IPv4 UDP endpoint as the kernel reports it (address and port in network byte order).
struct Endpoint {
  uint32_t addr = 0;
  uint16_t port = 0;
  bool operator==(const Endpoint&) const = default;
  std::string text() const;  ///< "127.0.0.1:47000"
};

/// A UDP socket (IPv4), bound to a local address, sending to one peer. It never adopts a sender
/// as its peer by itself: who may be answered is the protocol's decision (a valid HELLO).
class UdpSocket {
 public:
  UdpSocket() = default;
  ~UdpSocket();
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;
  /// Binds host:port (port 0: any); throws RuntimeFailure with errno's text ("address in use"
  /// for a port another socket has: the port is never shared).
  void bind(const std::string& host, int port);
  void set_peer(const std::string& host, int port);
  void set_peer(const Endpoint& e);
  const Endpoint& peer() const { return peer_; }
  bool has_peer() const { return peer_set_; }
  /// The bound address (after bind with port 0: the port the kernel chose).
  Endpoint local() const;
  /// Sends to the peer; false without a peer or when the kernel refuses.
  bool send(const uint8_t* data, size_t len);
  bool send_to(const Endpoint& to, const uint8_t* data, size_t len);
  /// Waits up to timeout_ns (0: poll) for one datagram; returns its size and, in *from, its
  /// sender; -1 when none came.
  long receive(uint8_t* buf, size_t cap, int64_t timeout_ns, Endpoint* from = nullptr);
  /// Stamps p with the session, the next sequence number (++seq) and the time, encodes it and
  /// sends it to the peer (or to *to); counts it in c.sent.
  void send_packet(Packet& p, uint32_t session, uint32_t& seq, LinkCounters& c,
                   const Endpoint* to = nullptr);

 private:
  int fd_ = -1;
  bool peer_set_ = false;
  Endpoint peer_;
};

/// Datagrams one receive call of either side reads at most before it goes back to its tick: a
/// flood from a local process delays a cycle by a bounded amount instead of holding it forever.
constexpr int kMaxDrain = 64;

}  // namespace vsfc::proto
