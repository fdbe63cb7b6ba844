"""The figures of Moon & Seo (IEEE Access 2022) that the whole workspace honours.

Every node, trainer and simulator takes its defaults from here, so that a
figure of the paper is written once. The safety limits of the drivers are not
the paper's: the wheel-command contract lives in guide_common.command.
"""

# Sampling and control.
STEP_S = 0.25
"""One multimodal sample and one control step, s (4 Hz)."""

# Stella B2 geometry (NTREX; exaroboticsri TMRStellaB2.py).
WHEEL_RADIUS_M = 0.0752
WHEELBASE_M = 0.289
GEAR_RATIO = 13.71
ENCODER_COUNTS_PER_MOTOR_REV = 1024

# Data collection (random guidance).
COLLECT_WHEEL_MIN_RADPS = 2.5
COLLECT_WHEEL_MAX_RADPS = 5.0
COLLECT_HOLD_MIN_STEPS = 4
COLLECT_HOLD_MAX_STEPS = 20
COLLECT_EPISODE_MIN_S = 15.0
COLLECT_EPISODE_MAX_S = 30.0
PAPER_PARTICIPANTS = 11
PAPER_EPISODES_PER_PARTICIPANT = 140

# The policy's stop degree: an episode stops when it exceeds this.
STOP_THRESHOLD = 0.5

# Omega.7 handle spring.
SPRING_K_NPM = 500.0
"""2-D spring toward the origin, N/m."""

# Xtion depth image.
DEPTH_WIDTH_PX = 640
DEPTH_HEIGHT_PX = 480

# VAE.
VAE_LATENT = 16
VAE_LR = 1e-3
VAE_EPOCHS = 200

# HPPN.
ACTION_SIZE = 2
FORCE_SIZE = 2
RESPONSE_SIZE = FORCE_SIZE + VAE_LATENT
ROBOT_LSTM_HIDDEN = 8
HUMAN_LSTM_HIDDEN = 64
LSTM_LAYERS = 2
HIDDEN_SIZE = LSTM_LAYERS * (ROBOT_LSTM_HIDDEN + HUMAN_LSTM_HIDDEN)
HPPN_WINDOW_STEPS = 20
HPPN_LR = 1e-2
HPPN_ROBOT_EPOCHS = 500
HPPN_HUMAN_EPOCHS = 80

# Linear policy and CMA-ES.
GOAL_POINTS = 16
FEATURE_SIZE = HIDDEN_SIZE + 2 * GOAL_POINTS
POLICY_ACTION_SIZE = 3
POLICY_PARAMS = POLICY_ACTION_SIZE * FEATURE_SIZE + POLICY_ACTION_SIZE
CMA_POPULATION = 32
CMA_PATHS_PER_CANDIDATE = 16
GOAL_PATH_LENGTH_M = 4.0
EPISODE_CAP_STEPS = 100
TIMEOUT_PENALTY = -500.0
REWARD_TIME_WEIGHT = -1.0
REWARD_FRECHET_WEIGHT = -100.0
REWARD_SPARC_WEIGHT = 30.0

# Baseline policy.
BASELINE_TARGET_SPEED_MPS = 0.36
BASELINE_LSTMS = 4
BASELINE_LSTM_HIDDEN = 8

