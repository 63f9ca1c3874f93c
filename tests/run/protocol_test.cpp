// Protocol v1: the CRC, encode/decode round trips of every type, rejection of bad packets, the
// sequence counters, and the fuzz target driven with seeded mutations.
#include "vsfc/run/protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace vsfc::proto {
namespace {

TEST(Protocol, Crc32CheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(crc32(reinterpret_cast<const uint8_t*>(s), 9), 0xCBF43926u);
}

Packet sample(Type t) {
  Packet p;
  p.h.type = t;
  p.h.session = 0xDEADBEEF;
  p.h.seq = 77;
  p.h.send_time_ns = 123456789012345ull;
  p.hello = {0x1122334455667788ull, 6, 6, 3, 57, 1766667};
  p.hello_ack = {0x8877665544332211ull, 0, Refusal::kTimeouts, 10};
  p.enable_ack = {42};
  p.state.tick = 1000;
  p.state.last_cmd_seq = 9;
  p.state.status = kEnabled | kFtSaturated;
  p.state.ft_seq = 5;
  p.state.rtt_ns = 31000;
  for (size_t i = 0; i < 6; ++i) {
    p.state.q[i] = 0.1 * static_cast<double>(i) + 1e-17;
    p.state.qd[i] = -0.2 * static_cast<double>(i);
    p.state.tau_applied[i] = 3.0 / 7.0 * static_cast<double>(i);
    p.state.wrench[i] = std::nextafter(1.0, 2.0) * static_cast<double>(i);
    p.command.tau[i] = 1.0 / 3.0 + static_cast<double>(i);
    p.command.q_d[i] = 2.0 * static_cast<double>(i);
    p.command.qd_d[i] = -1.0 * static_cast<double>(i);
  }
  p.command.reply_to = 76;
  p.command.mode = Mode::kTorque;
  p.command.valid_for_ticks = 3;
  p.stop.reason = 4;
  return p;
}

TEST(Protocol, EveryTypeRoundTripsBitForBit) {
  for (uint16_t t = 1; t <= 9; ++t) {
    const Packet p = sample(static_cast<Type>(t));
    uint8_t buf[kMaxPacket];
    const size_t n = encode(p, buf);
    EXPECT_EQ(n, kHeaderSize + payload_size(p.h.type) + 4);
    Packet q;
    ASSERT_EQ(decode(buf, n, q), ParseError::kOk) << t;
    EXPECT_EQ(q.h.session, p.h.session);
    EXPECT_EQ(q.h.seq, p.h.seq);
    EXPECT_EQ(q.h.send_time_ns, p.h.send_time_ns);
    if (p.h.type == Type::kState) {
      EXPECT_EQ(q.state.tick, p.state.tick);
      EXPECT_EQ(q.state.status, p.state.status);
      EXPECT_EQ(q.state.rtt_ns, p.state.rtt_ns);
      EXPECT_EQ(q.state.q, p.state.q);  // exact: doubles are copied, not printed
      EXPECT_EQ(q.state.wrench, p.state.wrench);
    }
    if (p.h.type == Type::kCommand) {
      EXPECT_EQ(q.command.tau, p.command.tau);
      EXPECT_EQ(q.command.reply_to, 76u);
      EXPECT_EQ(q.command.mode, Mode::kTorque);
    }
    if (p.h.type == Type::kHello) {
      EXPECT_EQ(q.hello.config_hash, p.hello.config_hash);
      EXPECT_EQ(q.hello.state_timeout_ticks, 3);
      EXPECT_EQ(q.hello.command_valid_ticks, 57);
      EXPECT_EQ(q.hello.position_period_ns, 1766667u);
    }
    if (p.h.type == Type::kHelloAck) {
      EXPECT_EQ(q.hello_ack.reason, Refusal::kTimeouts);
      EXPECT_EQ(q.hello_ack.command_valid_ticks, 10);
    }
  }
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
  bad[4] = 2;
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

TEST(Protocol, FuzzTargetSurvivesSeededMutations) {
  std::mt19937_64 rng(12345);
  uint8_t buf[kMaxPacket];
  long parsed = 0, non_finite = 0;
  const double evil[] = {std::nan(""), -std::nan(""), INFINITY, -INFINITY, 1e308, -1e308, 5e-324};
  for (int it = 0; it < 200000; ++it) {
    Packet p = sample(static_cast<Type>(1 + it % 9));
    size_t n = encode(p, buf);
    const int kind = static_cast<int>(rng() % 5);
    if (kind == 4) {  // an attack with a valid CRC: what a local process could send
      p.h.seq += rng() % 2 ? 1000000u : static_cast<uint32_t>(rng());
      p.h.session = rng() % 2 ? p.h.session : static_cast<uint32_t>(rng());
      std::array<double, 6>* fields[] = {&p.state.q,      &p.state.qd,    &p.state.tau_applied,
                                         &p.state.wrench, &p.command.tau, &p.command.q_d,
                                         &p.command.qd_d};
      (*fields[rng() % 7])[rng() % 6] = evil[rng() % 7];
      p.command.valid_for_ticks = static_cast<uint16_t>(rng());
      p.command.reply_to = static_cast<uint32_t>(rng());
      p.hello.command_valid_ticks = static_cast<uint16_t>(rng());
      p.hello.state_timeout_ticks = static_cast<uint16_t>(rng());
      n = encode(p, buf);
      Packet q;
      int i = 0;
      double v = 0;
      if (decode(buf, n, q) == ParseError::kOk && first_non_finite(q, i, v)) ++non_finite;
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
    if (decode(buf, n, q) == ParseError::kOk) ++parsed;
  }
  EXPECT_GT(parsed, 70000);     // the intact fifth and the attacks at least
  EXPECT_GT(non_finite, 2000);  // NaN and Inf in a field of a STATE or COMMAND are seen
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
