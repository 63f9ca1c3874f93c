// Fuzz target of the protocol v2 parser (libFuzzer entry point). Built with clang's
// -fsanitize=fuzzer it runs under libFuzzer; tests/run/protocol_test.cpp also drives it with
// seeded mutations of valid packets and with CRC-valid attacks (sequence jumps, NaN, Inf and
// 1e308 in the payload), so every CI run exercises it.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "vsfc/run/protocol.hpp"

namespace {

// The invariants of the finiteness check: it names a field exactly when one is not finite.
void check_finite(const vsfc::proto::Packet& p) {
  int index = -1;
  double value = 0;
  const char* field = vsfc::proto::first_non_finite(p, index, value);
  if (field && (std::isfinite(value) || index < 0 || index >= vsfc::proto::kMaxJoints))
    __builtin_trap();
  bool all = true;
  auto scan = [&](const auto& a) {
    for (double v : a) all = all && std::isfinite(v);
  };
  if (p.h.type == vsfc::proto::Type::kState) {
    scan(p.state.q), scan(p.state.qd), scan(p.state.tau_applied), scan(p.state.wrench);
  } else if (p.h.type == vsfc::proto::Type::kCommand) {
    scan(p.command.tau), scan(p.command.q_d), scan(p.command.qd_d);
  }
  if (all == (field != nullptr)) __builtin_trap();
}

// The input read as a stream of sequence numbers: the receiver's window never adopts a jump
// beyond kMaxSeqJump, and every packet is counted exactly once.
void check_sequence(const uint8_t* data, size_t size) {
  vsfc::proto::LinkCounters c;
  long accepted = 0;
  for (size_t i = 0; i + 4 <= size; i += 4) {
    uint32_t seq;
    std::memcpy(&seq, data + i, 4);
    const uint32_t before = c.last_seq;
    const bool first = !c.any;
    if (c.accept(seq)) {
      ++accepted;
      if (!first && (seq - before == 0 || seq - before > vsfc::proto::kMaxSeqJump))
        __builtin_trap();
      if (c.last_seq != seq) __builtin_trap();
    } else if (c.last_seq != before) {
      __builtin_trap();
    }
  }
  if (accepted + c.duplicates + c.reordered + c.jumps != c.received) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  vsfc::proto::Packet p;
  const vsfc::proto::ParseError e = vsfc::proto::decode(data, size, p);
  if (e == vsfc::proto::ParseError::kOk) {
    // A packet that parses re-encodes to a packet of the same size that parses again (padding
    // and reserved bytes may differ: they are written as zero).
    uint8_t buf[vsfc::proto::kMaxPacket];
    const size_t n = vsfc::proto::encode(p, buf);
    vsfc::proto::Packet q;
    if (n != size || vsfc::proto::decode(buf, n, q) != vsfc::proto::ParseError::kOk ||
        q.h.seq != p.h.seq || q.h.type != p.h.type)
      __builtin_trap();
    check_finite(p);
  }
  check_sequence(data, size);
  return 0;
}
