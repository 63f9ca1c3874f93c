#pragma once
// Numeric command-line flags. A flag that overrides a case key (--samples for verify.samples)
// obeys that key's range as the schema declares it, so the command line cannot accept what the
// case file refuses; a flag with no case key (--jobs) states its own range. Either way a bad
// value is an InputError (exit 2) naming the flag, the value and the allowed range.
#include <string>

#include "vsfc/io/schema.hpp"

namespace vsfc {

/// The declared range of a number or integer case key ("verify.samples"); throws std::logic_error
/// for a key the schema does not have (a programming error, not bad input).
schema::Num case_key_range(const std::string& key);

/// `text` as a whole number within the range of case key `key` (or within `range`).
long flag_integer(const std::string& flag, const std::string& text, const std::string& key);
long flag_integer(const std::string& flag, const std::string& text, const schema::Num& range);
/// `text` as a number within the range of case key `key` (nan is never allowed; inf only where
/// the key allows it).
double flag_number(const std::string& flag, const std::string& text, const std::string& key);

/// --shard K/N: two whole numbers, 1 <= K <= N <= max_n, nothing else.
void parse_shard(const std::string& text, long max_n, long& k, long& n);

}  // namespace vsfc
