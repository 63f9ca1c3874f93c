// Protocol v2: the CRC, encode/decode round trips of every type for 1..12 joints, the documented
// byte layout, rejection of bad packets (also joint entries beyond the session's count), the
// sequence counters, and the fuzz target driven with seeded mutations.
#include "vsfc/run/protocol.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace vsfc::proto {
namespace {

TEST(Protocol, Crc32CheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const uint8_t*>(s), 9), 0xCBF43926u);
}

// A packet of type t of a session with `joints` joints: every entry below it non-zero (so a
// swapped or shifted entry shows), every entry beyond it zero.
Packet sample(Type t, int joints = 6) {
  Packet p;
  p.h.type = t;
  p.h.session = 0xDEADBEEF;
  p.h.seq = 77;
  p.h.send_time_ns = 123456789012345ull;
  p.hello = {0x1122334455667788ull, static_cast<uint16_t>(joints), 6, 3, 57, 1766667};
  p.hello_ack = {0x8877665544332211ull, 0, Refusal::kTimeouts, 10, static_cast<uint16_t>(joints)};
  p.enable_ack = {42};
  p.state.tick = 1000;
  p.state.last_cmd_seq = 9;
  p.state.status = kEnabled | kFtSaturated;
  p.state.ft_seq = 5;
  p.state.rtt_ns = 31000;
  for (size_t i = 0; i < static_cast<size_t>(joints); ++i) {
    const double k = static_cast<double>(i + 1);
    p.state.q[i] = 0.1 * k + 1e-17;
    p.state.qd[i] = -0.2 * k;
    p.state.tau_applied[i] = 3.0 / 7.0 * k;
    p.command.tau[i] = 1.0 / 3.0 + k;
    p.command.q_d[i] = 2.0 * k;
    p.command.qd_d[i] = -1.0 * k;
  }
  for (size_t i = 0; i < 6; ++i)
    p.state.wrench[i] = std::nextafter(1.0, 2.0) * static_cast<double>(i);
  p.command.reply_to = 76;
  p.command.mode = Mode::kTorque;
  p.command.valid_for_ticks = 3;
  p.stop.reason = 4;
  return p;
}

TEST(Protocol, EveryTypeRoundTripsBitForBitForEveryJointCount) {
  for (const int joints : {1, 6, 7, 12})
    for (uint16_t t = 1; t <= 9; ++t) {
      SCOPED_TRACE(::testing::Message() << joints << " joints, type " << t);
      const Packet p = sample(static_cast<Type>(t), joints);
      uint8_t buf[kMaxPacket];
      const size_t n = encode(p, buf);
      EXPECT_EQ(n, kHeaderSize + payload_size(p.h.type) + 4);
      EXPECT_LE(n, kMaxPacket);
      Packet q;
      ASSERT_EQ(decode(buf, n, q, joints), ParseError::kOk);
      EXPECT_EQ(q.h.session, p.h.session);
      EXPECT_EQ(q.h.seq, p.h.seq);
      EXPECT_EQ(q.h.send_time_ns, p.h.send_time_ns);
      if (p.h.type == Type::kState) {
        EXPECT_EQ(q.state.tick, p.state.tick);
        EXPECT_EQ(q.state.status, p.state.status);
        EXPECT_EQ(q.state.rtt_ns, p.state.rtt_ns);
        EXPECT_EQ(q.state.q, p.state.q);  // exact: doubles are copied, not printed
        EXPECT_EQ(q.state.qd, p.state.qd);
        EXPECT_EQ(q.state.tau_applied, p.state.tau_applied);
        EXPECT_EQ(q.state.wrench, p.state.wrench);
      }
      if (p.h.type == Type::kCommand) {
        EXPECT_EQ(q.command.tau, p.command.tau);
        EXPECT_EQ(q.command.q_d, p.command.q_d);
        EXPECT_EQ(q.command.qd_d, p.command.qd_d);
        EXPECT_EQ(q.command.reply_to, 76u);
        EXPECT_EQ(q.command.mode, Mode::kTorque);
      }
      if (p.h.type == Type::kHello) {
        EXPECT_EQ(q.hello.config_hash, p.hello.config_hash);
        EXPECT_EQ(q.hello.joints, joints);
        EXPECT_EQ(q.hello.state_timeout_ticks, 3);
        EXPECT_EQ(q.hello.command_valid_ticks, 57);
        EXPECT_EQ(q.hello.position_period_ns, 1766667u);
      }
      if (p.h.type == Type::kHelloAck) {
        EXPECT_EQ(q.hello_ack.reason, Refusal::kTimeouts);
        EXPECT_EQ(q.hello_ack.command_valid_ticks, 10);
        EXPECT_EQ(q.hello_ack.joints, joints);
      }
    }
}

double f64_at(const uint8_t* buf, size_t offset) {
  double v;
  std::memcpy(&v, buf + offset, 8);
  return v;
}

// The offsets and sizes of docs/protocol.md's tables, read back from encoded bytes: a bridge
// written from the document reads what vsfc sends.
TEST(Protocol, TheWireLayoutIsTheDocumentedOne) {
  EXPECT_EQ(kVersion, 2);
  EXPECT_EQ(payload_size(Type::kHello), 24u);
  EXPECT_EQ(payload_size(Type::kHelloAck), 16u);
  EXPECT_EQ(payload_size(Type::kState), 368u);
  EXPECT_EQ(payload_size(Type::kCommand), 296u);
  EXPECT_LE(kHeaderSize + payload_size(Type::kState) + 4, kMaxPacket);  // 404, the largest
  uint8_t buf[kMaxPacket];
  const Packet st = sample(Type::kState, 7);
  ASSERT_EQ(encode(st, buf), 404u);
  uint16_t version;
  std::memcpy(&version, buf + 4, 2);
  EXPECT_EQ(version, 2);
  const size_t P = kHeaderSize;  // payload offsets are from here
  for (size_t j = 0; j < 12; ++j) {
    EXPECT_EQ(f64_at(buf, P + 32 + 8 * j), st.state.q[j]) << j;
    EXPECT_EQ(f64_at(buf, P + 128 + 8 * j), st.state.qd[j]) << j;
    EXPECT_EQ(f64_at(buf, P + 224 + 8 * j), st.state.tau_applied[j]) << j;
  }
  for (size_t j = 0; j < 6; ++j) EXPECT_EQ(f64_at(buf, P + 320 + 8 * j), st.state.wrench[j]) << j;
  const Packet cmd = sample(Type::kCommand, 7);
  ASSERT_EQ(encode(cmd, buf), 332u);
  for (size_t j = 0; j < 12; ++j) {
    EXPECT_EQ(f64_at(buf, P + 8 + 8 * j), cmd.command.tau[j]) << j;
    EXPECT_EQ(f64_at(buf, P + 104 + 8 * j), cmd.command.q_d[j]) << j;
    EXPECT_EQ(f64_at(buf, P + 200 + 8 * j), cmd.command.qd_d[j]) << j;
  }
  const Packet ack = sample(Type::kHelloAck, 7);
  ASSERT_EQ(encode(ack, buf), 52u);
  uint16_t joints;
  std::memcpy(&joints, buf + P + 12, 2);
  EXPECT_EQ(joints, 7);
  EXPECT_EQ(buf[P + 14], 0);
  EXPECT_EQ(buf[P + 15], 0);
}

// Entries beyond the session's joints must be zero: anything else (also NaN, also in a field
// the mode does not use) is a sender that disagrees about the arm, and the packet is refused.
TEST(Protocol, AJointEntryBeyondTheSessionsCountIsRefused) {
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  for (const int joints : {1, 6, 7, 11}) {
    for (const Type t : {Type::kState, Type::kCommand})
      for (int field = 0; field < 3; ++field)
        for (const double v : {1e-300, -2.0, nan, inf}) {
          SCOPED_TRACE(::testing::Message() << joints << " joints, field " << field << ", " << v);
          Packet p = sample(t, joints);
          JointArray* a[2][3] = {{&p.state.q, &p.state.qd, &p.state.tau_applied},
                                 {&p.command.tau, &p.command.q_d, &p.command.qd_d}};
          (*a[t == Type::kCommand][field])[static_cast<size_t>(joints)] = v;
          uint8_t buf[kMaxPacket];
          const size_t n = encode(p, buf);
          Packet q;
          EXPECT_EQ(decode(buf, n, q, joints), ParseError::kJointPadding);
          // The same bytes are a valid packet of a session with one joint more (NaN aside:
          // finiteness is the receiver's next check, first_non_finite).
          EXPECT_EQ(decode(buf, n, q, joints + 1), ParseError::kOk);
          EXPECT_EQ(decode(buf, n, q), ParseError::kOk);  // no session: not checked
        }
    // Negative zero is zero.
    Packet p = sample(Type::kState, joints);
    p.state.qd[static_cast<size_t>(joints)] = -0.0;
    uint8_t buf[kMaxPacket];
    Packet q;
    EXPECT_EQ(decode(buf, encode(p, buf), q, joints), ParseError::kOk);
  }
  // The other types have no joint arrays: any session's count decodes them.
  for (const Type t : {Type::kHello, Type::kHelloAck, Type::kEnableAck, Type::kStop}) {
    uint8_t buf[kMaxPacket];
    Packet q;
    EXPECT_EQ(decode(buf, encode(sample(t, 12), buf), q, 1), ParseError::kOk);
  }
  EXPECT_STREQ(to_string(ParseError::kJointPadding),
               "a joint entry beyond the session's joint count is not zero");
}

TEST(Protocol, BadPacketsAreRejectedWithTheirReason) {
  const Packet p = sample(Type::kState);
  uint8_t buf[kMaxPacket];
  const size_t n = encode(p, buf);
  Packet q;
  EXPECT_EQ(decode(buf, 10, q), ParseError::kShort);
  EXPECT_EQ(decode(buf, n - 1, q), ParseError::kLength);
  uint8_t bad[kMaxPacket];
  std::memcpy(bad, buf, n);
  bad[100] ^= 1;
  EXPECT_EQ(decode(bad, n, q), ParseError::kCrc);
  std::memcpy(bad, buf, n);
  bad[0] = 'X';
  EXPECT_EQ(decode(bad, n, q), ParseError::kMagic);
  std::memcpy(bad, buf, n);
  bad[4] = 1;  // a packet of protocol v1 (6 joints, other sizes)
  EXPECT_EQ(decode(bad, n, q), ParseError::kVersion);
  std::memcpy(bad, buf, n);
  bad[6] = 99;
  EXPECT_EQ(decode(bad, n, q), ParseError::kType);
}

TEST(Protocol, CountersSeeGapsDuplicatesAndReordering) {
  LinkCounters c;
  EXPECT_TRUE(c.accept(1));
  EXPECT_TRUE(c.accept(2));
  EXPECT_FALSE(c.accept(2));  // duplicate
  EXPECT_TRUE(c.accept(5));   // 3 and 4 missing
  EXPECT_EQ(c.gaps, 2);
  EXPECT_FALSE(c.accept(4));  // late: dropped, no longer a gap
  EXPECT_EQ(c.gaps, 1);
  EXPECT_EQ(c.duplicates, 1);
  EXPECT_EQ(c.reordered, 1);
  EXPECT_TRUE(c.accept(0xFFFFFFF0u) == false);  // far behind: stale
}

TEST(Protocol, CountersDropAJumpBeyondTheWindowWithoutAdoptingIt) {
  LinkCounters c;
  EXPECT_TRUE(c.accept(5));
  EXPECT_FALSE(c.accept(5 + 1000000));  // a jump: dropped, not adopted
  EXPECT_EQ(c.jumps, 1);
  EXPECT_TRUE(c.accept(6));  // the stream goes on
  EXPECT_EQ(c.gaps, 0);
  EXPECT_EQ(c.reordered, 0);
  EXPECT_TRUE(c.accept(6 + kMaxSeqJump));  // the largest accepted jump
  EXPECT_EQ(c.gaps, static_cast<long>(kMaxSeqJump) - 1);
  EXPECT_FALSE(c.accept(6 + 2 * kMaxSeqJump + 1));
  EXPECT_EQ(c.jumps, 2);
  LinkCounters w;  // across the wrap of 2^32
  EXPECT_TRUE(w.accept(0xFFFFFFFEu));
  EXPECT_TRUE(w.accept(3));
  EXPECT_EQ(w.gaps, 4);
  EXPECT_FALSE(w.accept(3 + 0x80000000u));
}

TEST(Protocol, ConfigHashSeesEveryField) {
  double tau[6] = {97, 186, 89, 24, 20, 21}, qd[6] = {8, 10, 10, 5, 5, 5};
  const uint64_t h = config_hash(6, 1766667, 6, tau, qd);
  EXPECT_EQ(h, config_hash(6, 1766667, 6, tau, qd));
  EXPECT_NE(h, config_hash(6, 1766668, 6, tau, qd));
  EXPECT_NE(h, config_hash(6, 1766667, 5, tau, qd));
  tau[3] = 25;
  EXPECT_NE(h, config_hash(6, 1766667, 6, tau, qd));
}

// FNV-1a 64 of a text, written from docs/protocol.md (not from protocol.cpp).
uint64_t fnv1a(const std::string& s) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

// The hash is the documented text's, over the joint count and every one of the n limits: a
// 7-joint arm whose first six limits equal a 6-joint arm's has another hash, and so has one that
// differs only in its last joint's limit (the 12th of 12).
TEST(Protocol, ConfigHashIsTheDocumentedTextOverAllNJoints) {
  const double tau[12] = {320, 320, 176, 176, 110, 40, 40, 1, 2, 3, 4, 5};
  const double qd[12] = {1.48, 1.48, 1.74, 1.3, 2.26, 2.35, 2.35, 6, 7, 8, 9, 1e300};
  EXPECT_EQ(config_hash(7, 1766667, 6, tau, qd),
            fnv1a("vsfc-protocol-2;joints=7;T_P_ns=1766667;divider=6;units=SI"
                  ";tau_max=320;tau_max=320;tau_max=176;tau_max=176;tau_max=110;tau_max=40"
                  ";tau_max=40;qd_max=1.48;qd_max=1.48;qd_max=1.74;qd_max=1.3;qd_max=2.26"
                  ";qd_max=2.35;qd_max=2.35"));
  const double inf_tau[1] = {INFINITY}, third[1] = {1.0 / 3.0};
  EXPECT_EQ(config_hash(1, 1000, 1, inf_tau, third),
            fnv1a("vsfc-protocol-2;joints=1;T_P_ns=1000;divider=1;units=SI;tau_max=inf;"
                  "qd_max=0.333333333"));
  EXPECT_NE(config_hash(6, 1766667, 6, tau, qd), config_hash(7, 1766667, 6, tau, qd));
  double last[12];
  std::copy(qd, qd + 12, last);
  last[11] = 1e299;
  EXPECT_NE(config_hash(12, 1766667, 6, tau, qd), config_hash(12, 1766667, 6, tau, last));
  EXPECT_EQ(config_hash(11, 1766667, 6, tau, qd), config_hash(11, 1766667, 6, tau, last));
}

TEST(Protocol, UrlsAreCheckedWithClearMessages) {
  std::string host;
  int port = 0;
  parse_udp_url("udp://127.0.0.1:47000", host, port);
  EXPECT_EQ(host, "127.0.0.1");
  EXPECT_EQ(port, 47000);
  for (const char* bad : {"tcp://1.2.3.4:5", "udp://localhost:5", "udp://1.2.3.4",
                          "udp://1.2.3.4:0", "udp://1.2.3.4:99999", "udp://1.2.3.4:12x"})
    EXPECT_ANY_THROW(parse_udp_url(bad, host, port)) << bad;
}

// Seeded mutations of valid packets of 6-, 7- and 12-joint sessions through the fuzz target and
// the session's decode: random bit flips, truncations, random bytes, and CRC-valid attacks with
// NaN, Inf or huge values in a joint entry (within the session's joints: first_non_finite sees
// it; beyond them: kJointPadding) or in the wrench.
TEST(Protocol, FuzzTargetSurvivesSeededMutations) {
  const double evil[] = {std::nan(""), -std::nan(""), INFINITY, -INFINITY, 1e308, -1e308, 5e-324};
  for (const int joints : {6, 7, 12}) {
    SCOPED_TRACE(::testing::Message() << joints << " joints");
    std::mt19937_64 rng(12345 + static_cast<uint64_t>(joints));
    uint8_t buf[kMaxPacket];
    long parsed = 0, non_finite = 0, padding = 0, attacks_beyond = 0;
    for (int it = 0; it < 100000; ++it) {
      Packet p = sample(static_cast<Type>(1 + it % 9), joints);
      size_t n = encode(p, buf);
      const int kind = static_cast<int>(rng() % 5);
      if (kind == 4) {  // an attack with a valid CRC: what a local process could send
        p.h.seq += rng() % 2 ? 1000000u : static_cast<uint32_t>(rng());
        p.h.session = rng() % 2 ? p.h.session : static_cast<uint32_t>(rng());
        const size_t field = rng() % 7;
        const double v = evil[rng() % 7];
        size_t i = 0;
        if (field == 3) {
          i = rng() % 6;
          p.state.wrench[i] = v;
        } else {
          JointArray* a[] = {&p.state.q,     &p.state.qd,    &p.state.tau_applied, nullptr,
                             &p.command.tau, &p.command.q_d, &p.command.qd_d};
          i = rng() % kMaxJoints;
          (*a[field])[i] = v;
        }
        const bool beyond = field != 3 && i >= static_cast<size_t>(joints) && v != 0;
        const bool applies = (field < 4) == (p.h.type == Type::kState) &&
                             (p.h.type == Type::kState || p.h.type == Type::kCommand);
        p.command.valid_for_ticks = static_cast<uint16_t>(rng());
        p.command.reply_to = static_cast<uint32_t>(rng());
        p.hello.command_valid_ticks = static_cast<uint16_t>(rng());
        p.hello.state_timeout_ticks = static_cast<uint16_t>(rng());
        n = encode(p, buf);
        Packet q;
        int idx = 0;
        double val = 0;
        const ParseError e = decode(buf, n, q, joints);
        if (applies && beyond) {
          ++attacks_beyond;
          EXPECT_EQ(e, ParseError::kJointPadding);
        }
        if (e == ParseError::kJointPadding) ++padding;
        if (e == ParseError::kOk && first_non_finite(q, idx, val)) {
          ++non_finite;
          EXPECT_LT(idx, joints);  // entries beyond are zero once decoded
        }
      } else if (kind == 0) {  // flip bits
        for (int k = 0; k < 1 + static_cast<int>(rng() % 4); ++k)
          buf[rng() % n] ^= static_cast<uint8_t>(1u << (rng() % 8));
      } else if (kind == 1) {  // truncate or extend
        n = rng() % kMaxPacket;
      } else if (kind == 2) {  // random bytes behind a valid magic
        for (size_t i = 4; i < n; ++i) buf[i] = static_cast<uint8_t>(rng());
      }  // kind 3: intact
      LLVMFuzzerTestOneInput(buf, n);
      Packet q;
      const ParseError e = decode(buf, n, q, joints);
      if (e == ParseError::kOk) {
        ++parsed;
        for (size_t i = static_cast<size_t>(joints); i < kMaxJoints; ++i) {
          ASSERT_EQ(q.state.q[i], 0.0);
          ASSERT_EQ(q.command.tau[i], 0.0);
        }
      }
    }
    EXPECT_GT(parsed, 30000);    // the intact fifth and most attacks at least
    EXPECT_GT(non_finite, 500);  // NaN and Inf in a field of a STATE or COMMAND are seen
    EXPECT_GE(padding, attacks_beyond);
    if (joints < kMaxJoints) {
      EXPECT_GT(attacks_beyond, 300);
    }
  }
}

// A receiver's window against a stream of legitimate packets (in order, some lost) with
// injected duplicates, stale ones and jumps far ahead: every legitimate packet that arrives is
// accepted, no injected one ever is.
TEST(Protocol, SequenceWindowAcceptsTheStreamAndNoInjectedJump) {
  std::mt19937_64 rng(7);
  LinkCounters c;
  uint32_t seq = 0xFFFFF000u;  // wraps through 2^32 on the way
  long legit = 0, accepted_legit = 0, injected = 0;
  for (int it = 0; it < 200000; ++it) {
    if (rng() % 10 == 0) {                                                   // an injected packet
      const uint32_t bad = rng() % 3 == 0   ? c.last_seq                     // duplicate
                           : rng() % 2 == 0 ? c.last_seq - 1 - rng() % 1000  // stale
                                            : c.last_seq + kMaxSeqJump + 1 + rng() % 100000000;
      ++injected;
      EXPECT_FALSE(c.accept(bad)) << bad;
      continue;
    }
    seq += 1 + (rng() % 20 == 0 ? rng() % 50 : 0);  // a few lost
    ++legit;
    accepted_legit += c.accept(seq);
  }
  EXPECT_EQ(accepted_legit, legit);
  EXPECT_EQ(c.duplicates + c.reordered + c.jumps, injected);
}

}  // namespace
}  // namespace vsfc::proto
