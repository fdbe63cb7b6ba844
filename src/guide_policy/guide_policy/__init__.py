"""Linear guidance policy, its CMA-ES trainer on the HPPN, and the LSTM baseline."""
