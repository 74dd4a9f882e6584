#!/usr/bin/env bash
# Fails when a project C++ file differs from what .clang-format says (the formatting authority).
set -euo pipefail
cd "$1"
clang_format=${2:-clang-format}
mapfile -t files < <(find common dem coupling fem validation tests bench -name '*.cpp' -o -name '*.hpp' | sort)
bad=0
for f in "${files[@]}"; do
  if ! "$clang_format" --dry-run --Werror "$f" >/dev/null 2>&1; then
    echo "not formatted: $f (run: clang-format -i $f)"
    bad=1
  fi
done
echo "checked ${#files[@]} files"
exit $bad
