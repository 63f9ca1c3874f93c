#include "vsfc/case/case.hpp"

namespace vsfc {

std::string Case::where(const std::string& key) const {
  auto it = provenance.find(key);
  if (it == provenance.end()) return file.empty() ? "(command line)" : file;
  return it->second;
}

}  // namespace vsfc
