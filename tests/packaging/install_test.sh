#!/usr/bin/env bash
# Installs the build into a temporary DESTDIR with prefix /usr and checks the FHS layout,
# that a second install keeps a locally changed /etc/scooterd/scooterd.toml (the shipped
# one goes beside it as scooterd.toml.dist), and, where dpkg-deb exists, the .deb of CPack.
#   install_test.sh BUILD_DIR SOURCE_DIR PROGRAM[,PROGRAM...]
set -euo pipefail
build=$1 source=$2
IFS=, read -r -a programs <<<"$3"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
errors=0
fail() { echo "FAIL: $*" >&2; errors=$((errors + 1)); }
expect_file() { [[ -f $1 ]] || fail "missing after install: ${1#"$work"/root}"; }

dest=$work/root
echo "--- cmake --install $build --prefix /usr (DESTDIR=$dest)"
DESTDIR=$dest cmake --install "$build" --prefix /usr >"$work/install1.log" ||
  { cat "$work/install1.log"; fail "cmake --install failed"; exit 1; }

for p in "${programs[@]}"; do
  [[ -x $dest/usr/bin/$p ]] || fail "program /usr/bin/$p missing or not executable"
done
[[ ! -e $dest/usr/bin/scooter-config-doc ]] || fail "scooter-config-doc is a build tool, not installed"
expect_file "$dest/etc/scooterd/scooterd.toml"
cmp -s "$dest/etc/scooterd/scooterd.toml" "$source/config/scooterd.toml" ||
  fail "/etc/scooterd/scooterd.toml differs from config/scooterd.toml"
[[ ! -e $dest/etc/scooterd/scooterd.toml.dist ]] || fail "a first install wrote scooterd.toml.dist"
expect_file "$dest/usr/lib/systemd/system/scooterd.service"
expect_file "$dest/usr/lib/sysusers.d/scooterd.conf"
expect_file "$dest/usr/lib/tmpfiles.d/scooterd.conf"
expect_file "$dest/usr/lib/udev/rules.d/99-scooterd.rules"
for doc in README.md scooter.dbc can-protocol.md configuration.md map-format.md; do
  expect_file "$dest/usr/share/doc/scooterd/$doc"
done
for world in "$source"/sim/worlds/*.toml; do
  expect_file "$dest/usr/share/scooterd/worlds/$(basename "$world")"
done
# The unit's paths are the installed ones.
grep -q '^ExecStart=/usr/bin/scooterd --config /etc/scooterd/scooterd.toml' \
  "$dest/usr/lib/systemd/system/scooterd.service" || fail "the unit's ExecStart is not /usr/bin/scooterd --config /etc/scooterd/scooterd.toml"
# Nothing outside /usr and /etc.
outside=$(cd "$dest" && find . -mindepth 1 -maxdepth 1 ! -name usr ! -name etc)
[[ -z $outside ]] || fail "installed outside /usr and /etc: $outside"
[[ ! -e $dest/usr/etc ]] || fail "config went to /usr/etc instead of /etc"

echo "--- second install over a locally changed config"
echo '# changed by the operator' >>"$dest/etc/scooterd/scooterd.toml"
cp "$dest/etc/scooterd/scooterd.toml" "$work/local.toml"
DESTDIR=$dest cmake --install "$build" --prefix /usr >"$work/install2.log" ||
  { cat "$work/install2.log"; fail "second cmake --install failed"; exit 1; }
cmp -s "$dest/etc/scooterd/scooterd.toml" "$work/local.toml" ||
  fail "the second install overwrote the operator's /etc/scooterd/scooterd.toml"
cmp -s "$dest/etc/scooterd/scooterd.toml.dist" "$source/config/scooterd.toml" ||
  fail "the second install did not put the shipped config beside it as scooterd.toml.dist"
grep -q "Keeping .*scooterd.toml" "$work/install2.log" || fail "the second install did not say it kept the config"

# sysusers.d entry applied to the DESTDIR (creates the user in its /etc/passwd only).
if command -v systemd-sysusers >/dev/null && [[ $(id -u) == 0 ]]; then
  systemd-sysusers --root="$dest" "$dest/usr/lib/sysusers.d/scooterd.conf" ||
    fail "systemd-sysusers refused scooterd.conf"
  grep -q '^scooterd:' "$dest/etc/passwd" || fail "systemd-sysusers did not create the scooterd user"
fi

if ! command -v dpkg-deb >/dev/null || ! command -v cpack >/dev/null; then
  ((errors == 0)) || exit 1
  echo "dpkg-deb or cpack not found: install layout checked, the .deb not built"
  exit 77
fi

echo "--- cpack -G DEB"
(cd "$work" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$work/deb" >"$work/cpack.log") ||
  { cat "$work/cpack.log"; fail "cpack -G DEB failed"; exit 1; }
deb=$(ls "$work"/deb/scooterd_*.deb 2>/dev/null | head -1)
[[ -n $deb ]] || { cat "$work/cpack.log"; fail "cpack wrote no scooterd_*.deb"; exit 1; }
echo "built $(basename "$deb")"
dpkg-deb -c "$deb" | awk '{print $6}' | sed 's|^\./|/|' >"$work/contents"
for f in /usr/bin/scooterd /usr/bin/scooter-canbus /etc/scooterd/scooterd.toml \
  /usr/lib/systemd/system/scooterd.service /usr/lib/sysusers.d/scooterd.conf \
  /usr/lib/tmpfiles.d/scooterd.conf /usr/share/doc/scooterd/scooter.dbc \
  /usr/share/scooterd/worlds/lab.toml; do
  grep -qx "$f" "$work/contents" || fail ".deb lacks $f"
done
if grep -v -E '^/(usr|etc)(/|$)' "$work/contents" | grep -v -x '/' | grep -q .; then
  fail ".deb holds files outside /usr and /etc: $(grep -v -E '^/(usr|etc)(/|$)' "$work/contents" | grep -v -x / | head -3)"
fi
grep -q '^/usr/bin/scooter-config-doc$' "$work/contents" && fail ".deb holds scooter-config-doc"
depends=$(dpkg-deb -f "$deb" Depends)
for dep in libopencv-core406 libgpiod2 libsystemd0 libspdlog1.10 libfmt9; do
  [[ $depends == *"$dep"* ]] || fail ".deb Depends lacks $dep (has: $depends)"
done
dpkg-deb -e "$deb" "$work/control"
grep -qx /etc/scooterd/scooterd.toml "$work/control/conffiles" ||
  fail "/etc/scooterd/scooterd.toml is not a conffile (dpkg would overwrite a changed config)"
for script in postinst prerm postrm; do
  [[ -x $work/control/$script ]] || { fail "maintainer script $script missing"; continue; }
  sh -n "$work/control/$script" || fail "$script is not valid sh"
done
grep -q systemd-sysusers "$work/control/postinst" || fail "postinst does not run systemd-sysusers"
grep -q systemd-tmpfiles "$work/control/postinst" || fail "postinst does not run systemd-tmpfiles"

if ((errors > 0)); then
  echo "$errors packaging check(s) failed"
  exit 1
fi
echo "install layout, kept config and the .deb are as they should be"
