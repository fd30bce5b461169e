# The shared part of the `backreach calibrate` test scripts, sourced after cli_lib.sh:
#   source "$(dirname "$0")/calib_lib.sh"
# It defines
#   off_pose            the [camera.pose] table of a configured ToF pose off the simulated kiosk's true one
#                       (position [0, 0.24, 0.04], rotation [55, 0, 0]) by a known offset: 20 mm / 20 mm /
#                       20 mm and 3, 2, 1.5 degrees, about 35 mm and 4 degrees in all
#   off_pose_config FILE FRAMES
#                       writes a configuration of that pose only, with FRAMES background frames (fewer under
#                       emulation; the hand is out of view while they are learned)
#   num NAME            the first number after "NAME": in $out (the command's JSON)
#   check NAME EXPR     one check that passes when EXPR (awk, the value as v) holds for num NAME
off_pose='[camera.pose]
position_m = [0.02, 0.26, 0.02]
rotation_deg = [58.0, 2.0, -1.5]'

off_pose_config() {
  printf '%s\n[pipeline]\nbackground_frames = %s\n' "$off_pose" "$2" >"$1"
}

num() { grep -oE "\"$1\":-?[0-9.e+-]+" <<<"$out" | head -1 | cut -d: -f2; }

check() {
  local v; v="$(num "$1")"
  if [ -n "$v" ] && awk -v v="$v" "BEGIN { exit !($2) }"; then ok "$1 = $v ($2)"; else bad "$1 = ${v:-missing} ($2)"; fi
}
