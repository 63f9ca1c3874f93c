#include "vsfc/case/case.hpp"

#include "vsfc/util/errors.hpp"

namespace vsfc {

std::string Case::where(const std::string& key) const {
  return key_where(file, provenance, key);
}

}  // namespace vsfc
