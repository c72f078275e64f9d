# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
#
# Source this file to work in the built workspace, as one would source
# /opt/ros/jazzy/setup.bash and install/setup.bash on a ROS machine:
#
#   source scripts/env.sh
#   ros2 run clutch_actuator <executable> [args]
#
# It activates .venv (where the ROS 2 Jazzy wheels live), overlays install/,
# keeps DDS discovery on this machine and puts the `ros2` shim on PATH.

_ca_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
if [ ! -x "$_ca_root/.venv/bin/python" ] || [ ! -f "$_ca_root/install/setup.bash" ]; then
  echo "clutch_actuator: workspace not built; run 'make setup' in $_ca_root" >&2
  return 1 2>/dev/null || exit 1
fi
export VIRTUAL_ENV="$_ca_root/.venv"
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
case ":$PATH:" in *":$_ca_root/scripts/bin:"*) ;; *) export PATH="$_ca_root/scripts/bin:$PATH" ;; esac
case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;;
  *) export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
# colcon's setup scripts reference unset variables; source them leniently.
_ca_nounset=0; case $- in *u*) _ca_nounset=1; set +u ;; esac
COLCON_CURRENT_PREFIX="$_ca_root/install" . "$_ca_root/install/setup.bash"
[ "$_ca_nounset" = 1 ] && set -u
# DDS discovery stays on this machine. The ROS domain is the user's: every shell
# that sources this file meets the others on it (ROS's default 0 when unset).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
case $- in *i*)
  if [ -n "${ROS_DOMAIN_ID:-}" ]; then _ca_domain="$ROS_DOMAIN_ID (from ROS_DOMAIN_ID)"
  else _ca_domain='0 (ROS default; set ROS_DOMAIN_ID to change it)'; fi
  echo "clutch_actuator: ROS domain $_ca_domain, discovery on localhost" >&2
  unset _ca_domain ;;
esac
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Compiled plant kernels are cached outside the source tree.
export NUMBA_CACHE_DIR="${NUMBA_CACHE_DIR:-$_ca_root/build/numba-cache}"
unset _ca_root _ca_nounset
