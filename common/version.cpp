#include "common/version.hpp"

#include "enduring_git_sha.hpp"
#include "enduring_version.hpp"

namespace enduring {
const char* version() {
  return ENDURING_VERSION;
}
const char* git_sha() {
  return ENDURING_GIT_SHA;
}
} // namespace enduring
