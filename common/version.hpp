// The program's version and the git commit it was built from (recorded in every output file).
#pragma once

namespace enduring {
const char* version();
const char* git_sha();
} // namespace enduring
