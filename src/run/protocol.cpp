// vsfc bridge protocol v2 (include/vsfc/run/protocol.hpp, docs/protocol.md).
#include "vsfc/run/protocol.hpp"

#include <arpa/inet.h>
#include <fmt/format.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>

#include "vsfc/model/robot_model.hpp"
#include "vsfc/util/errors.hpp"

static_assert(std::endian::native == std::endian::little,
              "the protocol's byte order is little-endian, as is every supported host");
static_assert(vsfc::kMaxDof <= vsfc::proto::kMaxJoints,
              "every arm a model can describe must fit the protocol's joint arrays");

namespace vsfc::proto {

namespace {

// Explicit field-by-field (de)serialisation: no struct padding or alignment on the wire.
struct Out {
  uint8_t* p;
  size_t n = 0;
  template <class T>
  void put(T v) {
    std::memcpy(p + n, &v, sizeof v);
    n += sizeof v;
  }
  template <size_t N>
  void put_all(const std::array<double, N>& a) {
    for (double v : a) put(v);
  }
  void pad(size_t k) {
    std::memset(p + n, 0, k);
    n += k;
  }
};
struct In {
  const uint8_t* p;
  size_t n = 0;
  template <class T>
  T get() {
    T v;
    std::memcpy(&v, p + n, sizeof v);
    n += sizeof v;
    return v;
  }
  template <size_t N>
  void get_all(std::array<double, N>& a) {
    for (double& v : a) v = get<double>();
  }
};

}  // namespace

const char* to_string(ParseError e) {
  switch (e) {
    case ParseError::kOk:
      return "ok";
    case ParseError::kShort:
      return "shorter than a header";
    case ParseError::kMagic:
      return "bad magic";
    case ParseError::kVersion:
      return "unsupported version";
    case ParseError::kType:
      return "unknown type";
    case ParseError::kLength:
      return "length does not match the type";
    case ParseError::kCrc:
      return "CRC mismatch";
    case ParseError::kJointPadding:
      return "a joint entry beyond the session's joint count is not zero";
  }
  return "?";
}

size_t payload_size(Type t) {
  switch (t) {
    case Type::kHello:
      return 24;
    case Type::kHelloAck:
      return 16;
    case Type::kEnable:
      return 0;
    case Type::kEnableAck:
      return 8;
    case Type::kState:
      return 8 + 4 * 5 + 4 + 8 * kMaxJoints * 3 + 8 * 6;  // 368
    case Type::kCommand:
      return 4 + 2 + 2 + 8 * kMaxJoints * 3;  // 296
    case Type::kStop:
    case Type::kFault:
      return 4;
    case Type::kStopAck:
      return 0;
  }
  return 0;
}

size_t encode(const Packet& p, uint8_t* buf) {
  Out o{buf};
  const size_t len = payload_size(p.h.type);
  o.put(p.h.magic);
  o.put(p.h.version);
  o.put(static_cast<uint16_t>(p.h.type));
  o.put(p.h.session);
  o.put(p.h.seq);
  o.put(p.h.send_time_ns);
  o.put(static_cast<uint16_t>(len));
  o.pad(6);
  switch (p.h.type) {
    case Type::kHello:
      o.put(p.hello.config_hash);
      o.put(p.hello.joints);
      o.put(p.hello.divider);
      o.put(p.hello.state_timeout_ticks);
      o.put(p.hello.command_valid_ticks);
      o.put(p.hello.position_period_ns);
      break;
    case Type::kHelloAck:
      o.put(p.hello_ack.config_hash);
      o.put(p.hello_ack.accepted);
      o.put(static_cast<uint8_t>(p.hello_ack.reason));
      o.put(p.hello_ack.command_valid_ticks);
      o.put(p.hello_ack.joints);
      o.pad(2);
      break;
    case Type::kEnableAck:
      o.put(p.enable_ack.enable_tick);
      break;
    case Type::kState:
      o.put(p.state.tick);
      o.put(p.state.last_cmd_seq);
      o.put(p.state.status);
      o.put(p.state.ft_seq);
      o.put(p.state.rtt_ns);
      o.pad(4);
      o.pad(4);
      o.put_all(p.state.q);
      o.put_all(p.state.qd);
      o.put_all(p.state.tau_applied);
      o.put_all(p.state.wrench);
      break;
    case Type::kCommand:
      o.put(p.command.reply_to);
      o.put(static_cast<uint16_t>(p.command.mode));
      o.put(p.command.valid_for_ticks);
      o.put_all(p.command.tau);
      o.put_all(p.command.q_d);
      o.put_all(p.command.qd_d);
      break;
    case Type::kStop:
    case Type::kFault:
      o.put(p.stop.reason);
      break;
    case Type::kEnable:
    case Type::kStopAck:
      break;
  }
  o.put(crc32(buf, o.n));
  return o.n;
}

namespace {
// Entries beyond the session's joints must be zero (either sign); NaN is not.
bool padded(const JointArray& a, int joints) {
  for (size_t i = static_cast<size_t>(joints); i < a.size(); ++i)
    if (a[i] != 0.0) return false;
  return true;
}
}  // namespace

ParseError decode(const uint8_t* buf, size_t len, Packet& out, int joints) {
  joints = std::clamp(joints, 0, kMaxJoints);
  if (len < kHeaderSize + 4) return ParseError::kShort;
  In i{buf};
  out.h.magic = i.get<uint32_t>();
  if (out.h.magic != kMagic) return ParseError::kMagic;
  out.h.version = i.get<uint16_t>();
  if (out.h.version != kVersion) return ParseError::kVersion;
  const uint16_t type = i.get<uint16_t>();
  if (type < 1 || type > 9) return ParseError::kType;
  out.h.type = static_cast<Type>(type);
  out.h.session = i.get<uint32_t>();
  out.h.seq = i.get<uint32_t>();
  out.h.send_time_ns = i.get<uint64_t>();
  out.h.payload_len = i.get<uint16_t>();
  const size_t want = payload_size(out.h.type);
  if (out.h.payload_len != want || len != kHeaderSize + want + 4) return ParseError::kLength;
  uint32_t crc;
  std::memcpy(&crc, buf + kHeaderSize + want, 4);
  if (crc != crc32(buf, kHeaderSize + want)) return ParseError::kCrc;
  i.n = kHeaderSize;
  switch (out.h.type) {
    case Type::kHello:
      out.hello.config_hash = i.get<uint64_t>();
      out.hello.joints = i.get<uint16_t>();
      out.hello.divider = i.get<uint16_t>();
      out.hello.state_timeout_ticks = i.get<uint16_t>();
      out.hello.command_valid_ticks = i.get<uint16_t>();
      out.hello.position_period_ns = i.get<uint64_t>();
      break;
    case Type::kHelloAck: {
      out.hello_ack.config_hash = i.get<uint64_t>();
      out.hello_ack.accepted = i.get<uint8_t>();
      const uint8_t reason = i.get<uint8_t>();
      if (reason > 2) return ParseError::kType;
      out.hello_ack.reason = static_cast<Refusal>(reason);
      out.hello_ack.command_valid_ticks = i.get<uint16_t>();
      out.hello_ack.joints = i.get<uint16_t>();
      break;
    }
    case Type::kEnableAck:
      out.enable_ack.enable_tick = i.get<uint64_t>();
      break;
    case Type::kState:
      out.state.tick = i.get<uint64_t>();
      out.state.last_cmd_seq = i.get<uint32_t>();
      out.state.status = i.get<uint32_t>();
      out.state.ft_seq = i.get<uint32_t>();
      out.state.rtt_ns = i.get<uint32_t>();
      i.n += 8;
      i.get_all(out.state.q);
      i.get_all(out.state.qd);
      i.get_all(out.state.tau_applied);
      i.get_all(out.state.wrench);
      if (!padded(out.state.q, joints) || !padded(out.state.qd, joints) ||
          !padded(out.state.tau_applied, joints))
        return ParseError::kJointPadding;
      break;
    case Type::kCommand: {
      out.command.reply_to = i.get<uint32_t>();
      const uint16_t mode = i.get<uint16_t>();
      if (mode > 2) return ParseError::kType;
      out.command.mode = static_cast<Mode>(mode);
      out.command.valid_for_ticks = i.get<uint16_t>();
      i.get_all(out.command.tau);
      i.get_all(out.command.q_d);
      i.get_all(out.command.qd_d);
      if (!padded(out.command.tau, joints) || !padded(out.command.q_d, joints) ||
          !padded(out.command.qd_d, joints))
        return ParseError::kJointPadding;
      break;
    }
    case Type::kStop:
    case Type::kFault:
      out.stop.reason = i.get<uint32_t>();
      break;
    case Type::kEnable:
    case Type::kStopAck:
      break;
  }
  return ParseError::kOk;
}

const char* first_non_finite(const Packet& p, int& index, double& value) {
  auto check = [&](const auto& a) {
    for (size_t i = 0; i < a.size(); ++i)
      if (!std::isfinite(a[i])) {
        index = static_cast<int>(i);
        value = a[i];
        return true;
      }
    return false;
  };
  if (p.h.type == Type::kState) {
    if (check(p.state.q)) return "q";
    if (check(p.state.qd)) return "qd";
    if (check(p.state.tau_applied)) return "tau_applied";
    if (check(p.state.wrench)) return "wrench";
  } else if (p.h.type == Type::kCommand) {
    if (check(p.command.tau)) return "tau";
    if (check(p.command.q_d)) return "q_d";
    if (check(p.command.qd_d)) return "qd_d";
  }
  return nullptr;
}

uint32_t crc32(const uint8_t* data, size_t len) {
  static const auto table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < len; ++i) c = table[(c ^ data[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

bool LinkCounters::accept(uint32_t seq) {
  ++received;
  if (!any) {
    any = true;
    last_seq = seq;
    return true;
  }
  if (seq == last_seq) {
    ++duplicates;
    return false;
  }
  if (static_cast<int32_t>(seq - last_seq) < 0) {
    ++reordered;
    if (gaps > 0) --gaps;  // it was counted as a gap when a newer one arrived first
    return false;
  }
  if (seq - last_seq > kMaxSeqJump) {
    ++jumps;
    return false;
  }
  gaps += static_cast<long>(seq - last_seq - 1);
  last_seq = seq;
  return true;
}

std::string LinkCounters::text() const {
  return fmt::format(
      "{} received, {} sent, {} lost (gaps), {} duplicates, {} reordered, {} CRC failures, "
      "{} malformed, {} wrong session, {} expired, {} from other sources, {} jumps",
      received, sent, gaps, duplicates, reordered, crc_failures, malformed, wrong_session, expired,
      foreign, jumps);
}

uint64_t config_hash(int joints, uint64_t position_period_ns, int divider, const double* tau_max,
                     const double* qd_max, bool joint_position) {
  std::string s = fmt::format("vsfc-protocol-{};joints={};T_P_ns={};divider={};units=SI", kVersion,
                              joints, position_period_ns, divider);
  for (int i = 0; i < joints; ++i) s += fmt::format(";tau_max={:.9g}", tau_max[i]);
  for (int i = 0; i < joints; ++i) s += fmt::format(";qd_max={:.9g}", qd_max[i]);
  if (joint_position) s += ";command=position";
  uint64_t h = 14695981039346656037ull;  // FNV-1a 64 offset basis (v1 had a digit missing)
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

uint64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
}

void sleep_until(uint64_t t_ns) {
  timespec ts{static_cast<time_t>(t_ns / 1000000000ull), static_cast<long>(t_ns % 1000000000ull)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void UdpSocket::send_packet(Packet& p, uint32_t session, uint32_t& seq, LinkCounters& c,
                            const Endpoint* to) {
  p.h.session = session;
  p.h.seq = ++seq;
  p.h.send_time_ns = now_ns();
  uint8_t buf[kMaxPacket];
  const size_t n = encode(p, buf);
  if (to)
    send_to(*to, buf, n);
  else
    send(buf, n);
  ++c.sent;
}

std::string Endpoint::text() const {
  in_addr a{};
  a.s_addr = addr;
  char host[INET_ADDRSTRLEN] = "?";
  inet_ntop(AF_INET, &a, host, sizeof host);
  return fmt::format("{}:{}", host, ntohs(port));
}

void parse_udp_url(const std::string& url, std::string& host, int& port, const std::string& flag) {
  const std::string who = flag.empty() ? fmt::format("'{}'", url) : fmt::format("{} {}", flag, url);
  auto fail = [&](const std::string& what) {
    throw InputError(fmt::format(
        "{}: {}; expected udp://HOST:PORT with HOST an IPv4 address and PORT in 1..65535, e.g. "
        "udp://127.0.0.1:47000",
        who, what));
  };
  const std::string pre = "udp://";
  if (url.rfind(pre, 0) != 0) fail("not a udp:// address");
  const std::string rest = url.substr(pre.size());
  const size_t colon = rest.rfind(':');
  if (rest.empty()) fail("the host and the port are empty");
  const size_t bracket = rest.find(']');  // [::1] has colons of its own
  if (colon == std::string::npos || (bracket != std::string::npos && colon < bracket))
    fail("no port");
  host = rest.substr(0, colon);
  const std::string p = rest.substr(colon + 1);
  if (host.empty()) fail("the host is empty");
  if (p.empty()) fail("the port is empty");
  if (p.find_first_not_of("0123456789") != std::string::npos || p.size() > 5)
    fail(fmt::format("the port '{}' is not a number in 1..65535", p));
  port = std::stoi(p);
  if (port < 1 || port > 65535) fail(fmt::format("the port {} is not in 1..65535", port));
  in_addr a{};
  if (inet_pton(AF_INET, host.c_str(), &a) != 1)
    fail(fmt::format("the host '{}' is not an IPv4 address (names and IPv6 are not supported)",
                     host));
}

namespace {
sockaddr_in make_addr(const std::string& host, int port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1)
    throw InputError(fmt::format("'{}' is not an IPv4 address", host));
  return a;
}
}  // namespace

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) ::close(fd_);
}

void UdpSocket::bind(const std::string& host, int port) {
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw RuntimeFailure(fmt::format("socket: {}", std::strerror(errno)));
  // No SO_REUSEADDR: with it a second socket could bind a port in use and share (or steal) its
  // datagrams; a port in use must be refused here, not found out as "no HELLO arrived".
  const sockaddr_in a = make_addr(host, port);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const int e = errno;
    if (e == EADDRINUSE)
      throw RuntimeFailure(fmt::format(
          "cannot bind udp://{}:{}: address in use (another vsfc plant or another program has "
          "this port; stop it or choose another port)",
          host, port));
    throw RuntimeFailure(fmt::format("cannot bind udp://{}:{}: {}", host, port, std::strerror(e)));
  }
}

void UdpSocket::set_peer(const std::string& host, int port) {
  const sockaddr_in a = make_addr(host, port);
  set_peer(Endpoint{a.sin_addr.s_addr, a.sin_port});
}

void UdpSocket::set_peer(const Endpoint& e) {
  peer_ = e;
  peer_set_ = true;
}

Endpoint UdpSocket::local() const {
  sockaddr_in a{};
  socklen_t l = sizeof a;
  if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &l) != 0) return {};
  return {a.sin_addr.s_addr, a.sin_port};
}

bool UdpSocket::send(const uint8_t* data, size_t len) {
  return peer_set_ && send_to(peer_, data, len);
}

bool UdpSocket::send_to(const Endpoint& to, const uint8_t* data, size_t len) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = to.addr;
  a.sin_port = to.port;
  return ::sendto(fd_, data, len, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&a), sizeof a) ==
         static_cast<ssize_t>(len);
}

long UdpSocket::receive(uint8_t* buf, size_t cap, int64_t timeout_ns, Endpoint* from) {
  if (timeout_ns > 0) {
    pollfd p{fd_, POLLIN, 0};
    timespec ts{static_cast<time_t>(timeout_ns / 1000000000),
                static_cast<long>(timeout_ns % 1000000000)};
    if (::ppoll(&p, 1, &ts, nullptr) <= 0) return -1;
  }
  sockaddr_in a{};
  socklen_t fl = sizeof a;
  const ssize_t r = ::recvfrom(fd_, buf, cap, MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&a), &fl);
  if (r < 0) return -1;
  if (from) *from = Endpoint{a.sin_addr.s_addr, a.sin_port};
  return static_cast<long>(r);
}

}  // namespace vsfc::proto
