# Source this file (bash) to get bt-synth and the built ROS workspace:
#   source env.sh
_auvbt_top=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [ -f "$_auvbt_top/catkin_ws/devel/setup.bash" ]; then
  source "$_auvbt_top/catkin_ws/devel/setup.bash"
fi
export PATH="$_auvbt_top/.venv/bin:$PATH"
unset _auvbt_top
