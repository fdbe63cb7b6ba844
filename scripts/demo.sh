#!/usr/bin/env bash
# The guide demo: the paper's pipeline, as far as it is built, on simulated participants.
#   1. a live data-collection session: drivers, participant, recorder, random guidance,
#      each its own process over DDS, recorded to a rosbag2 bag;
#   2. an offline dataset of simulated participants (the same models, no DDS);
#   3. the dataset reader over both, with what the participants did;
#   4. the depth VAE and the HPPN trained on all but the last two participants;
#   5. the HPPN evaluated on those two, never seen in training, against two baselines.
# Sizes are environment variables (defaults: ~10 minutes on two cores; the paper's sizes
# are 11 participants x 140 episodes, VAE 200 epochs, HPPN 500 / 80 epochs).
# Outputs go to runs/demo/ and bags/demo/ (not committed).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
DEMO_PARTICIPANTS=${DEMO_PARTICIPANTS:-12}
DEMO_EPISODES=${DEMO_EPISODES:-6}
DEMO_VAE_EPOCHS=${DEMO_VAE_EPOCHS:-12}
DEMO_ROBOT_EPOCHS=${DEMO_ROBOT_EPOCHS:-60}
DEMO_HUMAN_EPOCHS=${DEMO_HUMAN_EPOCHS:-30}
bags=bags/demo
rm -rf "$bags" runs/demo
mkdir -p "$bags" runs/demo

echo '== 1/5 live session over DDS (participant P00, one episode) =='
install/guide_sim/lib/guide_sim/live_session "$bags/live/P00" --episodes 1 \
  > runs/demo/live_session.log 2>&1 || { tail -30 runs/demo/live_session.log; exit 1; }
grep -E 'episode 0 (start|stop)|bag closed' runs/demo/live_session.log | sed 's/^\[[A-Z]*\] \[[0-9.]*\] //'

echo "== 2/5 offline dataset: $DEMO_PARTICIPANTS participants x $DEMO_EPISODES episodes =="
install/guide_sim/lib/guide_sim/collect "$bags/sim" --participants "$DEMO_PARTICIPANTS" \
  --episodes "$DEMO_EPISODES" --jobs 2 --no-progress

echo '== 3/5 reading the bags back =='
python scripts/demo_report.py "$bags/live" "$bags/sim"

held_out=$(printf 'P%02d P%02d' $((DEMO_PARTICIPANTS - 2)) $((DEMO_PARTICIPANTS - 1)))
echo "== 4/5 training the VAE and the HPPN (held out: $held_out) =="
install/guide_hppn/lib/guide_hppn/train_vae --data "$bags/sim" --out runs/demo/vae.pt \
  --epochs "$DEMO_VAE_EPOCHS" --held-out $held_out --no-progress
install/guide_hppn/lib/guide_hppn/train_hppn --data "$bags/sim" --vae runs/demo/vae.pt \
  --out runs/demo/hppn.pt --robot-epochs "$DEMO_ROBOT_EPOCHS" \
  --human-epochs "$DEMO_HUMAN_EPOCHS" --held-out $held_out --no-progress

echo "== 5/5 evaluating on the held-out participants =="
install/guide_hppn/lib/guide_hppn/evaluate_hppn --data "$bags/sim" --hppn runs/demo/hppn.pt \
  --vae runs/demo/vae.pt --participants $held_out --out runs/demo/eval
echo "demo: table runs/demo/eval/hppn_eval.md, paths runs/demo/eval/hppn_paths.png"
