// law.prm: the age-spectrum law's parameter file (docs/theory.md, "law.prm"). Declared through
// common/params.hpp (deal.II ParameterHandler) with validated ranges; this is the only part of
// coupling/ that sees deal.II. `enduring fit` writes the file, `point` and `couette` read it.
#pragma once

#include "common/params.hpp"
#include "coupling/law.hpp"

#include <string>

namespace enduring::law {

/// Declares sections Age partition, Breakage, Loading, Formation and Integration at the
/// current level, with Parameters::example() as the defaults.
void declare(params::Registry& r);
/// Reads them back and validates (InputError naming the key); prefix is the enclosing section.
Parameters read(const params::Registry& r, const std::string& prefix = "");
/// Parses a law.prm file (InputError on a bad entry; nothing is run).
Parameters read_file(const std::string& path);
/// The parameters as law.prm text that read_file() reads back to equal parameters.
std::string to_prm(const Parameters& p);

} // namespace enduring::law
