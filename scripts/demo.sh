#!/usr/bin/env bash
# The guide demo: the paper's pipeline, as far as it is built, on simulated participants.
#   1. a live data-collection session: drivers, participant, recorder, random guidance,
#      each its own process over DDS, recorded to a rosbag2 bag;
#   2. an offline dataset of simulated participants (the same models, no DDS);
#   3. the dataset reader over both, with what the participants did.
# Outputs go to runs/demo/ and bags/demo/ (not committed).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
DEMO_PARTICIPANTS=${DEMO_PARTICIPANTS:-6}
DEMO_EPISODES=${DEMO_EPISODES:-8}
bags=bags/demo
rm -rf "$bags" runs/demo
mkdir -p "$bags" runs/demo

echo '== 1/3 live session over DDS (participant P00, one episode) =='
install/guide_sim/lib/guide_sim/live_session "$bags/live/P00" --episodes 1 \
  > runs/demo/live_session.log 2>&1 || { tail -30 runs/demo/live_session.log; exit 1; }
grep -E 'episode 0 (start|stop)|bag closed' runs/demo/live_session.log | sed 's/^\[[A-Z]*\] \[[0-9.]*\] //'

echo "== 2/3 offline dataset: $DEMO_PARTICIPANTS participants x $DEMO_EPISODES episodes =="
install/guide_sim/lib/guide_sim/collect "$bags/sim" --participants "$DEMO_PARTICIPANTS" \
  --episodes "$DEMO_EPISODES" --jobs 2 --no-progress

echo '== 3/3 reading the bags back =='
python scripts/demo_report.py "$bags/live" "$bags/sim"
