#!/usr/bin/env bash
# The guide demo: the paper's whole method on simulated participants (scripts/demo.py):
# collect -> VAE -> HPPN -> evaluate -> CMA-ES (G Only, G + H) -> baseline -> user test
# -> results page. Stages are cached by their inputs and settings; sizes are DEMO_* variables,
# DEMO_SCALE=paper for the paper's. Outputs go to runs/demo/ and bags/demo/ (not committed),
# the results page to docs/results/demo.md (with its figures in docs/results/demo/).
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
exec python scripts/demo.py
