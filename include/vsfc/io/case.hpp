#pragma once
// Case files: TOML documents that describe one experiment (the document itself: case/case.hpp).
#include <string>
#include <vector>

#include "vsfc/case/assemble.hpp"
#include "vsfc/io/schema.hpp"

namespace vsfc {

/// Reads, overrides (`--set section.key=value`, value in TOML syntax, bare words as strings;
/// arrays of tables are indexed from 1, e.g. robot.joint[2].mass_kg=3) and validates a case.
/// Throws InputError naming file, line, key, value and the allowed range.
Case load_case(const std::string& path, const std::vector<std::string>& sets = {});

/// Like load_case, from TOML text; `name` is used in messages in place of a file name.
Case load_case_text(const std::string& text, const std::string& name,
                    const std::vector<std::string>& sets = {});

/// The case that a built-in robot name alone stands for, with overrides applied.
Case builtin_case(const std::string& robot_name, const std::vector<std::string>& sets = {});

/// The effective case as commented TOML (every default filled in); parses back to the same case.
std::string dump_case(const Case& c);

/// Every key of the case format, with type, unit, default, range and meaning.
std::vector<schema::KeyInfo> case_keys();

}  // namespace vsfc
