#!/usr/bin/env bash
# ROS 1 for mobipush.ros: Debian's packages (pure Python, built for the system's Python 3.11), made visible to the
# active virtual environment through a .pth file. Safe to run again. Without root or apt-get it says what is
# missing and exits 0 (the ROS tests then skip), unless MOBIPUSH_REQUIRE_ROS=1 (CI), where it fails.
set -uo pipefail
PACKAGES="ros-core python3-rospy python3-rosbag python3-roslaunch python3-geometry-msgs python3-nav-msgs
python3-sensor-msgs python3-std-msgs python3-rosgraph-msgs python3-diagnostic-msgs python3-visualization-msgs"
DIST=/usr/lib/python3/dist-packages
fail() {
  echo "setup-ros: $1" >&2
  if [ "${MOBIPUSH_REQUIRE_ROS:-0}" = "1" ]; then exit 1; fi
  echo "setup-ros: continuing without ROS; the ROS tests will be skipped" >&2
  exit 0
}
if ! command -v roscore >/dev/null 2>&1 || [ ! -d "$DIST/rospy" ] || [ ! -d "$DIST/visualization_msgs" ]; then
  command -v apt-get >/dev/null 2>&1 || fail "apt-get not found; install these Debian packages: $PACKAGES"
  SUDO=""
  if [ "$(id -u)" != "0" ]; then
    if sudo -n true 2>/dev/null; then SUDO="sudo -n"; else fail "root is needed to apt-get install: $PACKAGES"; fi
  fi
  echo "setup-ros: installing ROS 1 from Debian's packages (about a minute)" >&2
  $SUDO apt-get update -qq >/dev/null || fail "apt-get update failed"
  # shellcheck disable=SC2086
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $PACKAGES >/dev/null || fail "apt-get install failed"
fi
PY=${PYTHON:-python}
SITE=$("$PY" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])") || fail "no python to set up"
if [ -z "${VIRTUAL_ENV:-}" ] && [ -z "${PYTHON:-}" ]; then
  fail "activate the project's virtual environment first (the .pth file goes into its site-packages)"
fi
echo "$DIST" > "$SITE/mobipush-ros.pth"
# ROS 2's message packages (the ros2 extra) share these names; ROS 1 processes get Debian's first on their
# PYTHONPATH (mobipush.ros.stack does that), so check them the same way
PYTHONPATH="$("$PY" -c "from mobipush.ros.stack import ros1_python_path; print(ros1_python_path())")" \
  "$PY" -c "import rospy, rosbag, roslaunch, geometry_msgs.msg, nav_msgs.msg, sensor_msgs.msg, rosgraph_msgs.msg, diagnostic_msgs.msg, visualization_msgs.msg; import genpy; assert issubclass(geometry_msgs.msg.Twist, genpy.Message)" \
  || fail "ROS installed, but $PY cannot import rospy through $SITE/mobipush-ros.pth"
echo "setup-ros: ROS 1 ready for $PY ($SITE/mobipush-ros.pth -> $DIST)" >&2
