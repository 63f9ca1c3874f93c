// Fuzz target of the protocol v1 parser (libFuzzer entry point). Built with clang's
// -fsanitize=fuzzer it runs under libFuzzer; tests/run/protocol_test.cpp also drives it with
// seeded mutations of valid packets, so every CI run exercises it.
#include <cstddef>
#include <cstdint>

#include "vsfc/run/protocol.hpp"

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
  }
  return 0;
}
