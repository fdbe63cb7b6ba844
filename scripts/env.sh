# Source me: the guide workspace's environment (venv + built workspace).
_guide_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$_guide_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$_guide_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# shellcheck disable=SC1091
source "$_guide_root/install/setup.bash"
unset _guide_root
