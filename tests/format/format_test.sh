#!/usr/bin/env bash
# The layout of the C++ sources: every tracked C/C++ file (git ls-files) is as clang-format 14 writes it
# with the project's .clang-format, except the files listed in not-yet-formatted.txt (the known remainder).
# A listed file that is already formatted, or no longer tracked, fails the test too, so the list only
# shrinks. Prints "skipped" and exits 77 (ctest's SKIP_RETURN_CODE) without clang-format-14 or git.
# usage: format_test.sh SOURCE_DIR
set -u
root="${1:?usage: format_test.sh SOURCE_DIR}"
list="$root/tests/format/not-yet-formatted.txt"
fmt="${CLANG_FORMAT:-clang-format-14}"
command -v git >/dev/null || { echo "skipped: git is not installed (the files checked are git ls-files)"; exit 77; }
command -v "$fmt" >/dev/null || { echo "skipped: $fmt is not installed (install-deps.sh: clang-format-14)"; exit 77; }
"$fmt" --version | grep -q 'version 14\.' ||
  { echo "skipped: $fmt is not clang-format 14 ($("$fmt" --version)); other versions lay out differently"; exit 77; }
cd "$root" || exit 1
git rev-parse --is-inside-work-tree >/dev/null 2>&1 || { echo "skipped: $root is not a git checkout"; exit 77; }

mapfile -t tracked < <(git ls-files -- '*.cpp' '*.hpp' '*.h' '*.c' '*.cc')
mapfile -t listed < <(grep -v -e '^#' -e '^[[:space:]]*$' "$list")
declare -A is_listed=() is_tracked=()
for f in "${listed[@]}"; do is_listed[$f]=1; done
for f in "${tracked[@]}"; do is_tracked[$f]=1; done
checked=()
for f in "${tracked[@]}"; do [ -z "${is_listed[$f]:-}" ] && checked+=("$f"); done

# The files clang-format would change, one path per line (--ferror-limit=1 stops at a file's first difference).
# One clang-format per file: a crash of clang-format (it has crashed on some array initialisers) must not end
# the check of the files after it. A file it cannot lay out is printed as "crashed: FILE" on stderr, counted
# as not formatted, and fails the test unless it is listed.
differing() {
  local f out rc
  for f in "$@"; do
    out=$("$fmt" --dry-run -Werror --ferror-limit=1 --style=file "$f" 2>&1)
    rc=$?
    if [ "$rc" -eq 0 ]; then continue; fi
    if grep -q 'error: code should be clang-formatted' <<< "$out"; then
      echo "$f"
    else
      echo "crashed: $f ($fmt exit status $rc; listed files may be ones it cannot lay out)" >&2
      echo "$f"
    fi
  done
}
mapfile -t bad < <(differing "${checked[@]}")
listed_tracked=()
for f in "${listed[@]}"; do [ -n "${is_tracked[$f]:-}" ] && listed_tracked+=("$f"); done
mapfile -t still < <(differing "${listed_tracked[@]}")
declare -A is_still=()
for f in "${still[@]}"; do is_still[$f]=1; done

fail=0
for f in "${bad[@]}"; do
  echo "not formatted: $f (clang-format-14 -i --style=file $f)"
  fail=1
done
for f in "${listed[@]}"; do
  if [ -z "${is_tracked[$f]:-}" ]; then
    echo "listed but not tracked: $f (remove it from tests/format/not-yet-formatted.txt)"
    fail=1
  elif [ -z "${is_still[$f]:-}" ]; then
    echo "listed but already formatted: $f (remove it from tests/format/not-yet-formatted.txt)"
    fail=1
  fi
done
echo "format: ${#checked[@]} files checked, ${#bad[@]} not formatted; ${#listed[@]} listed as not yet formatted"
exit "$fail"
